#pragma once
// A pinhole camera: intrinsics, world-to-camera matrix, image size.
#include <glm/glm.hpp>

#include <string>

namespace splatrel {

// A pinhole camera: intrinsics in pixels and a world -> camera transform in the OpenCV convention
// (x right, y down, z forward). Pixel (i, j) has its center at (i + 0.5, j + 0.5).
struct Camera {
  int width = 0, height = 0;
  float fx = 0, fy = 0, cx = 0, cy = 0;
  glm::mat4 viewmat{1.0f};  // world -> camera
  std::string name;         // image file this camera belongs to, for messages

  // Camera center in world coordinates.
  glm::vec3 center() const {
    glm::mat3 R(viewmat);
    glm::vec3 t(viewmat[3]);
    return -glm::transpose(R) * t;
  }
  // The world point at camera-space depth z on the ray through pixel coordinates (px, py) (centers at +0.5).
  glm::vec3 pointAt(float px, float py, float z) const {
    glm::vec4 c((px - cx) / fx * z, (py - cy) / fy * z, z, 1.0f);
    return glm::vec3(glm::inverse(viewmat) * c);
  }
  // Same camera at 1/factor resolution.
  Camera downscaled(int factor) const {
    Camera c = *this;
    c.width = (width + factor - 1) / factor;
    c.height = (height + factor - 1) / factor;
    float sx = float(c.width) / float(width), sy = float(c.height) / float(height);
    c.fx *= sx;
    c.cx *= sx;
    c.fy *= sy;
    c.cy *= sy;
    return c;
  }
};

// The world -> camera transform (OpenCV axes) of a camera at `eye` looking at `target` with `up` up in the image:
// x = z cross up, y = z cross x. Looking along `up` itself, world z stands in for it.
inline glm::mat4 lookAtView(const glm::vec3& eye, const glm::vec3& target, const glm::vec3& up) {
  const glm::vec3 z = glm::normalize(target - eye);
  glm::vec3 x = glm::cross(z, up);
  if (glm::length(x) < 1e-5f) x = glm::cross(z, glm::vec3(0, 0, 1));
  x = glm::normalize(x);
  const glm::vec3 y = glm::cross(z, x);
  glm::mat4 V(1.0f);
  for (int i = 0; i < 3; ++i) {
    V[i][0] = x[i];
    V[i][1] = y[i];
    V[i][2] = z[i];
  }
  V[3] = glm::vec4(-glm::dot(x, eye), -glm::dot(y, eye), -glm::dot(z, eye), 1.0f);
  return V;
}

// Converts a camera-to-world matrix in the OpenGL/Blender convention (camera looks down -z, +y up) to our viewmat.
inline glm::mat4 viewFromOpenGLCameraToWorld(const glm::mat4& c2w) {
  glm::mat4 m = c2w;
  m[1] = -m[1];  // flip camera y and z axes (columns 1 and 2 of the rotation)
  m[2] = -m[2];
  return glm::inverse(m);
}

}  // namespace splatrel
