// Math shared by the projection kernels. Mirrors engine/raster/reference_rasterizer.cpp.
#ifndef SPLATREL_COMMON_GLSL
#define SPLATREL_COMMON_GLSL

const float SH_C0 = 0.28209479177387814;
const float SH_C1 = 0.4886025119029199;
const float SH_C2[5] = float[5](1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396);
const float SH_C3[7] = float[7](-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154,
                                -0.4570457994644658, 1.445305721320277, -0.5900435899266435);

// Camera center in world coordinates from the world -> camera matrix, as Camera::center().
vec3 cameraCenter(mat4 viewmat) { return -(transpose(mat3(viewmat)) * viewmat[3].xyz); }

// Real SH basis values for a unit direction, graphdeco ordering, up to `degree`.
void shBasis(vec3 d, uint degree, out float Y[16]) {
  for (int i = 0; i < 16; ++i) Y[i] = 0.0;
  float x = d.x, y = d.y, z = d.z;
  Y[0] = SH_C0;
  if (degree < 1u) return;
  Y[1] = -SH_C1 * y; Y[2] = SH_C1 * z; Y[3] = -SH_C1 * x;
  if (degree < 2u) return;
  float xx = x * x, yy = y * y, zz = z * z;
  Y[4] = SH_C2[0] * x * y; Y[5] = SH_C2[1] * y * z; Y[6] = SH_C2[2] * (2.0 * zz - xx - yy);
  Y[7] = SH_C2[3] * x * z; Y[8] = SH_C2[4] * (xx - yy);
  if (degree < 3u) return;
  Y[9] = SH_C3[0] * y * (3.0 * xx - yy); Y[10] = SH_C3[1] * x * y * z; Y[11] = SH_C3[2] * y * (4.0 * zz - xx - yy);
  Y[12] = SH_C3[3] * z * (2.0 * zz - 3.0 * xx - 3.0 * yy); Y[13] = SH_C3[4] * x * (4.0 * zz - xx - yy);
  Y[14] = SH_C3[5] * z * (xx - yy); Y[15] = SH_C3[6] * x * (xx - 3.0 * yy);
}

// Rotation matrix (columns) of a unit quaternion q = (w, x, y, z).
mat3 quatToMat(vec4 q) {
  float w = q.x, x = q.y, y = q.z, z = q.w;
  // GLSL mat3 constructor takes columns.
  return mat3(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y),
              2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x),
              2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y));
}

float sigmoid(float x) { return 1.0 / (1.0 + exp(-x)); }

#endif
