// glTF 2.0 -> SceneMesh with tinygltf (Debian ships it as a shared library).
#include <tiny_gltf.h>

#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>

#include <algorithm>
#include <cctype>
#include <functional>
#include <set>
#include <stdexcept>

#include "engine/scene/scene_mesh.h"

namespace splatrel {

namespace {
std::string classFromName(const std::string& name) {
  std::string s = name;
  while (!s.empty() &&
         (std::isdigit(static_cast<unsigned char>(s.back())) || s.back() == '_' || s.back() == '.' || s.back() == '-' || s.back() == ' '))
    s.pop_back();
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  for (char& c : s)
    if (c == '_') c = ' ';
  return s.empty() ? "object" : s;
}

nlohmann::json toJson(const tinygltf::Value& v) {
  switch (v.Type()) {
    case tinygltf::NULL_TYPE:
      return nullptr;
    case tinygltf::BOOL_TYPE:
      return v.Get<bool>();
    case tinygltf::INT_TYPE:
      return v.Get<int>();
    case tinygltf::REAL_TYPE:
      return v.Get<double>();
    case tinygltf::STRING_TYPE:
      return v.Get<std::string>();
    case tinygltf::ARRAY_TYPE: {
      nlohmann::json a = nlohmann::json::array();
      for (size_t i = 0; i < v.ArrayLen(); ++i) a.push_back(toJson(v.Get(int(i))));
      return a;
    }
    case tinygltf::OBJECT_TYPE: {
      nlohmann::json o = nlohmann::json::object();
      for (const auto& k : v.Keys()) o[k] = toJson(v.Get(k));
      return o;
    }
    default:
      return nullptr;
  }
}

glm::mat4 nodeMatrix(const tinygltf::Node& n) {
  if (n.matrix.size() == 16) {
    glm::dmat4 m = glm::make_mat4(n.matrix.data());
    return glm::mat4(m);
  }
  glm::dvec3 t(0.0), s(1.0);
  glm::dquat r(1, 0, 0, 0);
  if (n.translation.size() == 3) t = glm::dvec3(n.translation[0], n.translation[1], n.translation[2]);
  if (n.scale.size() == 3) s = glm::dvec3(n.scale[0], n.scale[1], n.scale[2]);
  if (n.rotation.size() == 4) r = glm::dquat(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);
  glm::dmat4 m = glm::dmat4(1.0);
  m[3] = glm::dvec4(t, 1.0);
  m = m * glm::dmat4(glm::mat3_cast(r));
  m[0] *= s.x;
  m[1] *= s.y;
  m[2] *= s.z;
  return glm::mat4(m);
}

// Accessor `idx` with its buffer view and buffer, every index checked (errors name the file and the accessor).
const tinygltf::Accessor& checkedAccessor(const tinygltf::Model& m, int idx, const std::string& path, bool needView) {
  if (idx < 0 || size_t(idx) >= m.accessors.size())
    throw std::runtime_error(path + ": accessor " + std::to_string(idx) + " does not exist (the file has " +
                             std::to_string(m.accessors.size()) + ")");
  const auto& acc = m.accessors[size_t(idx)];
  if (acc.bufferView < 0 && !needView) return acc;
  if (acc.bufferView < 0 || size_t(acc.bufferView) >= m.bufferViews.size())
    throw std::runtime_error(path + ": accessor " + std::to_string(idx) + " names buffer view " + std::to_string(acc.bufferView) +
                             " (the file has " + std::to_string(m.bufferViews.size()) + ")");
  const auto& view = m.bufferViews[size_t(acc.bufferView)];
  if (view.buffer < 0 || size_t(view.buffer) >= m.buffers.size())
    throw std::runtime_error(path + ": buffer view " + std::to_string(acc.bufferView) + " names buffer " + std::to_string(view.buffer) +
                             " (the file has " + std::to_string(m.buffers.size()) + ")");
  // A count the buffer cannot hold is refused before anything is allocated for it.
  if (acc.count > m.buffers[size_t(view.buffer)].data.size())
    throw std::runtime_error(path + ": accessor " + std::to_string(idx) + " claims " + std::to_string(acc.count) +
                             " elements, more than its buffer's bytes");
  return acc;
}

// Reads accessor `idx` as float vectors of `comps` components (normalized integers are converted).
std::vector<float> readFloats(const tinygltf::Model& m, int idx, int comps, const std::string& path) {
  const auto& acc = checkedAccessor(m, idx, path, false);
  if (acc.bufferView < 0) {
    if (acc.count > (size_t(1) << 26))
      throw std::runtime_error(path + ": accessor " + std::to_string(idx) + " claims " + std::to_string(acc.count) +
                               " elements without data");
    return std::vector<float>(acc.count * comps, 0.0f);
  }
  const auto& view = m.bufferViews[size_t(acc.bufferView)];
  const auto& buf = m.buffers[size_t(view.buffer)];
  const int nc = tinygltf::GetNumComponentsInType(acc.type);
  const int cs = tinygltf::GetComponentSizeInBytes(acc.componentType);
  if (nc <= 0 || cs <= 0) throw std::runtime_error(path + ": accessor " + std::to_string(idx) + " has an unknown type or component type");
  if (nc < comps)
    throw std::runtime_error(path + ": accessor " + std::to_string(idx) + " has " + std::to_string(nc) + " components, need " +
                             std::to_string(comps));
  const size_t stride = view.byteStride ? view.byteStride : size_t(nc * cs);
  const unsigned char* base = buf.data.data() + view.byteOffset + acc.byteOffset;
  if (view.byteOffset + acc.byteOffset + (acc.count ? (acc.count - 1) * stride + nc * cs : 0) > buf.data.size())
    throw std::runtime_error(path + ": accessor " + std::to_string(idx) + " runs past its buffer");
  std::vector<float> out(acc.count * comps);
  for (size_t i = 0; i < acc.count; ++i)
    for (int c = 0; c < comps; ++c) {
      const unsigned char* p = base + i * stride + c * cs;
      float v = 0;
      switch (acc.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT:
          std::memcpy(&v, p, 4);
          break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
          v = *p / (acc.normalized ? 255.0f : 1.0f);
          break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
          uint16_t u;
          std::memcpy(&u, p, 2);
          v = u / (acc.normalized ? 65535.0f : 1.0f);
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_BYTE:
          v = float(*reinterpret_cast<const int8_t*>(p)) / (acc.normalized ? 127.0f : 1.0f);
          break;
        case TINYGLTF_COMPONENT_TYPE_SHORT: {
          int16_t s;
          std::memcpy(&s, p, 2);
          v = s / (acc.normalized ? 32767.0f : 1.0f);
          break;
        }
        default:
          throw std::runtime_error(path + ": accessor " + std::to_string(idx) + " has an unsupported component type");
      }
      out[i * comps + c] = v;
    }
  return out;
}

std::vector<uint32_t> readIndices(const tinygltf::Model& m, int idx, const std::string& path) {
  const auto& acc = checkedAccessor(m, idx, path, true);
  const auto& view = m.bufferViews[size_t(acc.bufferView)];
  const auto& buf = m.buffers[size_t(view.buffer)];
  const int cs = tinygltf::GetComponentSizeInBytes(acc.componentType);
  if (cs != 1 && cs != 2 && cs != 4)
    throw std::runtime_error(path + ": index accessor " + std::to_string(idx) + " has an unsupported component type");
  const size_t stride = view.byteStride ? view.byteStride : size_t(cs);
  const unsigned char* base = buf.data.data() + view.byteOffset + acc.byteOffset;
  if (view.byteOffset + acc.byteOffset + (acc.count ? (acc.count - 1) * stride + cs : 0) > buf.data.size())
    throw std::runtime_error(path + ": index accessor " + std::to_string(idx) + " runs past its buffer");
  std::vector<uint32_t> out(acc.count);
  for (size_t i = 0; i < acc.count; ++i) {
    const unsigned char* p = base + i * stride;
    if (cs == 1) out[i] = *p;
    else if (cs == 2) {
      uint16_t u;
      std::memcpy(&u, p, 2);
      out[i] = u;
    } else std::memcpy(&out[i], p, 4);
  }
  return out;
}
}  // namespace

namespace {
// A texture at half its size (2x2 box filter of the encoded values; an odd last row or column is dropped).
void halve(SceneTexture& t) {
  const int w = std::max(1, t.width / 2), h = std::max(1, t.height / 2);
  std::vector<uint32_t> out(size_t(w) * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      uint32_t sum[4] = {0, 0, 0, 0};
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
          const uint32_t v = t.rgba8[size_t(std::min(2 * y + dy, t.height - 1)) * t.width + std::min(2 * x + dx, t.width - 1)];
          for (int k = 0; k < 4; ++k) sum[k] += (v >> (8 * k)) & 0xFFu;
        }
      uint32_t v = 0;
      for (int k = 0; k < 4; ++k) v |= ((sum[k] + 2) / 4) << (8 * k);
      out[size_t(y) * w + x] = v;
    }
  t.width = w, t.height = h, t.rgba8 = std::move(out);
}

}  // namespace

// The renderer holds every texel in one storage buffer: past the budget (fixed, so every device renders the same
// bits) the largest textures are halved until the total fits; one warning says so.
void limitSceneTexels(SceneMesh& scene, size_t budget) {
  auto total = [&] {
    size_t n = 0;
    for (const auto& t : scene.textures) n += t.rgba8.size();
    return n;
  };
  const size_t before = total();
  int halvings = 0;
  while (total() > budget) {
    size_t largest = 0;
    for (size_t i = 1; i < scene.textures.size(); ++i)
      if (scene.textures[i].rgba8.size() > scene.textures[largest].rgba8.size()) largest = i;
    halve(scene.textures[largest]);
    ++halvings;
  }
  if (halvings)
    scene.warnings.push_back("textures hold " + std::to_string(before) + " texels, over the renderer's " + std::to_string(budget) +
                             ": the largest halved " + std::to_string(halvings) + " times (" + std::to_string(total()) + " texels)");
}

namespace {

SceneMesh loadGltfSceneUnchecked(const std::string& path) {
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  bool binary = path.size() > 4 && (path.substr(path.size() - 4) == ".glb" || path.substr(path.size() - 4) == ".GLB");
  bool ok = binary ? loader.LoadBinaryFromFile(&model, &err, &warn, path) : loader.LoadASCIIFromFile(&model, &err, &warn, path);
  if (!ok) throw std::runtime_error(path + ": cannot load glTF: " + (err.empty() ? "unknown error" : err));
  SceneMesh scene;
  if (!warn.empty()) scene.warnings.push_back(warn);
  const std::set<std::string> supported = {"KHR_materials_emissive_strength"};
  for (const auto& e : model.extensionsUsed)
    if (!supported.count(e)) scene.warnings.push_back("extension " + e + " is not supported and is ignored");
  scene.nodeCount = model.nodes.size();

  // Textures: base color only (images no material uses that way, normal or roughness maps, are left out), decoded
  // by tinygltf into RGBA8 (other channel layouts expanded).
  std::vector<bool> baseColorImage(model.images.size(), false);
  for (const auto& mat : model.materials) {
    const int ti = mat.pbrMetallicRoughness.baseColorTexture.index;
    if (ti >= 0 && ti < int(model.textures.size()) && model.textures[ti].source >= 0 &&
        model.textures[ti].source < int(model.images.size()))
      baseColorImage[size_t(model.textures[ti].source)] = true;
  }
  std::vector<int> imageToTexture(model.images.size(), -1);
  for (size_t i = 0; i < model.images.size(); ++i) {
    if (!baseColorImage[i]) continue;
    const auto& im = model.images[i];
    if (im.width <= 0 || im.height <= 0 || im.image.empty()) {
      scene.warnings.push_back("image " + std::to_string(i) + " (" + im.uri + ") could not be decoded; its materials use the factor only");
      continue;
    }
    SceneTexture t;
    t.width = im.width;
    t.height = im.height;
    t.rgba8.resize(size_t(im.width) * im.height);
    const int comp = im.component, bits = im.bits;
    for (size_t p = 0; p < t.rgba8.size(); ++p) {
      uint8_t c[4] = {0, 0, 0, 255};
      for (int k = 0; k < comp && k < 4; ++k) c[k] = bits == 16 ? im.image[(p * comp + k) * 2 + 1] : im.image[p * comp + k];
      if (comp == 1 || comp == 2) {
        c[1] = c[2] = c[0];
        if (comp == 2) c[3] = bits == 16 ? im.image[(p * comp + 1) * 2 + 1] : im.image[p * comp + 1];
      }
      t.rgba8[p] = uint32_t(c[0]) | uint32_t(c[1]) << 8 | uint32_t(c[2]) << 16 | uint32_t(c[3]) << 24;
    }
    imageToTexture[i] = int(scene.textures.size());
    scene.textures.push_back(std::move(t));
  }
  limitSceneTexels(scene);
  for (const auto& mat : model.materials) {
    SceneMaterial sm;
    const auto& f = mat.pbrMetallicRoughness.baseColorFactor;
    if (f.size() == 4) sm.baseColor = glm::vec4(f[0], f[1], f[2], f[3]);
    int ti = mat.pbrMetallicRoughness.baseColorTexture.index;
    if (ti >= 0 && ti < int(model.textures.size())) {
      int src = model.textures[ti].source;
      if (src >= 0 && src < int(imageToTexture.size())) sm.texture = imageToTexture[src];
    }
    scene.materials.push_back(sm);
  }
  const uint32_t defaultMaterial = uint32_t(scene.materials.size());
  scene.materials.push_back(SceneMaterial{});

  // Objects: nodes with extras.class when the file uses that convention, else every node with a mesh.
  bool classed = false;
  for (const auto& n : model.nodes)
    if (n.extras.IsObject() && n.extras.Has("class")) classed = true;
  std::vector<int> nodeObject(model.nodes.size(), 0);
  bool instancingWarned = false, primitiveWarned = false, orthoWarned = false;
  auto nodeName = [&](int ni) { return "node " + std::to_string(ni) + " ('" + model.nodes[size_t(ni)].name + "')"; };
  std::vector<uint8_t> visited(model.nodes.size(), 0);
  std::function<void(int, const glm::mat4&, int)> visit = [&](int ni, const glm::mat4& parentM, int owner) {
    if (ni < 0 || size_t(ni) >= model.nodes.size())
      throw std::runtime_error(path + ": node " + std::to_string(ni) + " does not exist (the file has " +
                               std::to_string(model.nodes.size()) + " nodes)");
    if (visited[size_t(ni)])
      throw std::runtime_error(path + ": " + nodeName(ni) + " is reached twice (in glTF a node has at most one parent)");
    visited[size_t(ni)] = 1;
    const auto& n = model.nodes[size_t(ni)];
    if (n.mesh >= int(model.meshes.size()))
      throw std::runtime_error(path + ": " + nodeName(ni) + " names mesh " + std::to_string(n.mesh) + ", the file has " +
                               std::to_string(model.meshes.size()) + " meshes");
    glm::mat4 M = parentM * nodeMatrix(n);
    bool isObject = classed ? (n.extras.IsObject() && n.extras.Has("class")) : n.mesh >= 0;
    int obj = owner;
    if (isObject) {
      SceneObject o;
      o.id = int(scene.objects.size()) + 1;
      o.node = ni;
      o.name = n.name.empty() ? "node" + std::to_string(ni) : n.name;
      o.extras = toJson(n.extras);
      o.className = o.extras.is_object() && o.extras.contains("class") && o.extras["class"].is_string()
                        ? o.extras["class"].get<std::string>()
                        : classFromName(o.name);
      o.parent = owner;
      o.mesh = n.mesh;
      scene.objects.push_back(o);
      obj = o.id;
    }
    nodeObject[ni] = obj;
    if (n.camera >= 0 && n.camera < int(model.cameras.size())) {
      const auto& cam = model.cameras[n.camera];
      if (cam.type == "perspective") {
        SceneCamera sc;
        sc.name = n.name.empty() ? "camera" + std::to_string(n.camera) : n.name;
        // The node's rotation and translation only: a camera's scale must not skew its axes.
        glm::mat4 R = M;
        for (int k = 0; k < 3; ++k) R[k] = glm::vec4(glm::normalize(glm::vec3(M[k])), 0.0f);
        sc.cameraToWorld = R;
        sc.yfov = float(cam.perspective.yfov);
        sc.aspectRatio = float(cam.perspective.aspectRatio);
        scene.cameras.push_back(sc);
      } else if (!orthoWarned) {
        scene.warnings.push_back("orthographic cameras are not supported and are skipped");
        orthoWarned = true;
      }
    }
    if (n.extensions.count("EXT_mesh_gpu_instancing") && !instancingWarned) {
      scene.warnings.push_back("EXT_mesh_gpu_instancing is not supported: instanced nodes are drawn once");
      instancingWarned = true;
    }
    if (n.mesh >= 0 && obj > 0) {
      if (scene.objects[obj - 1].mesh != n.mesh) scene.objects[obj - 1].mesh = isObject ? n.mesh : -1;
      glm::mat3 Nm = glm::transpose(glm::inverse(glm::mat3(M)));
      for (const auto& prim : model.meshes[size_t(n.mesh)].primitives) {
        if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1) {
          if (!primitiveWarned) scene.warnings.push_back("non-triangle primitives (points, lines, strips) are skipped");
          primitiveWarned = true;
          continue;
        }
        auto it = prim.attributes.find("POSITION");
        if (it == prim.attributes.end()) continue;
        std::vector<float> pos = readFloats(model, it->second, 3, path);
        size_t nv = pos.size() / 3;
        std::vector<float> nor, uv;
        if (auto in = prim.attributes.find("NORMAL"); in != prim.attributes.end()) nor = readFloats(model, in->second, 3, path);
        if (auto iu = prim.attributes.find("TEXCOORD_0"); iu != prim.attributes.end()) uv = readFloats(model, iu->second, 2, path);
        std::vector<float> col;  // linear RGB (an alpha channel is not used)
        if (auto ic = prim.attributes.find("COLOR_0"); ic != prim.attributes.end()) col = readFloats(model, ic->second, 3, path);
        if (!col.empty() && col.size() != 3 * nv)
          throw std::runtime_error(path + ": COLOR_0 of mesh " + std::to_string(n.mesh) + " has another count than POSITION");
        if (!uv.empty() && uv.size() != 2 * nv)
          throw std::runtime_error(path + ": TEXCOORD_0 of mesh " + std::to_string(n.mesh) + " has another count than POSITION");
        if (!nor.empty() && nor.size() != 3 * nv)
          throw std::runtime_error(path + ": NORMAL of mesh " + std::to_string(n.mesh) + " has another count than POSITION");
        std::vector<uint32_t> idx;
        if (prim.indices >= 0) idx = readIndices(model, prim.indices, path);
        else
          for (uint32_t i = 0; i < nv; ++i) idx.push_back(i);
        const uint32_t base = uint32_t(scene.positions.size());
        for (size_t v = 0; v < nv; ++v) {
          glm::vec3 p = glm::vec3(M * glm::vec4(pos[3 * v], pos[3 * v + 1], pos[3 * v + 2], 1.0f));
          scene.positions.push_back(p);
          glm::vec3 nn = nor.empty() ? glm::vec3(0, 1, 0) : glm::normalize(Nm * glm::vec3(nor[3 * v], nor[3 * v + 1], nor[3 * v + 2]));
          scene.normals.push_back(nn);
          scene.uvs.push_back(uv.empty() ? glm::vec2(0) : glm::vec2(uv[2 * v], uv[2 * v + 1]));
          if (!col.empty() && scene.colors.size() + 1 < scene.positions.size())
            scene.colors.resize(scene.positions.size() - 1, glm::vec3(1.0f));
          if (!col.empty() || !scene.colors.empty())
            scene.colors.push_back(col.empty() ? glm::vec3(1.0f) : glm::vec3(col[3 * v], col[3 * v + 1], col[3 * v + 2]));
          auto& o = scene.objects[obj - 1];
          o.bboxMin = glm::min(o.bboxMin, p);
          o.bboxMax = glm::max(o.bboxMax, p);
          scene.boundsMin = glm::min(scene.boundsMin, p);
          scene.boundsMax = glm::max(scene.boundsMax, p);
        }
        if (prim.material >= int(scene.materials.size()) - 1)
          throw std::runtime_error(path + ": mesh " + std::to_string(n.mesh) + " of " + nodeName(ni) + " names material " +
                                   std::to_string(prim.material) + ", the file has " + std::to_string(scene.materials.size() - 1));
        const uint32_t mat = prim.material >= 0 ? uint32_t(prim.material) : defaultMaterial;
        for (size_t t = 0; t + 2 < idx.size(); t += 3) {
          if (idx[t] >= nv || idx[t + 1] >= nv || idx[t + 2] >= nv)
            throw std::runtime_error(path + ": index out of range in mesh " + std::to_string(n.mesh));
          scene.triangles.push_back(glm::uvec3(base + idx[t], base + idx[t + 1], base + idx[t + 2]));
          scene.triangleMaterial.push_back(mat);
          scene.triangleObject.push_back(uint32_t(obj));
        }
      }
    }
    for (int c : n.children) visit(c, M, obj);
  };
  int sceneIndex = model.defaultScene >= 0 ? model.defaultScene : 0;
  if (!model.scenes.empty()) {
    if (sceneIndex >= int(model.scenes.size()))
      throw std::runtime_error(path + ": 'scene' is " + std::to_string(sceneIndex) + ", the file has " +
                               std::to_string(model.scenes.size()) + " scenes");
    for (int root : model.scenes[size_t(sceneIndex)].nodes) visit(root, glm::mat4(1.0f), 0);
  } else {
    std::vector<bool> isChild(model.nodes.size(), false);
    for (const auto& n : model.nodes)
      for (int c : n.children)
        if (c >= 0 && size_t(c) < isChild.size()) isChild[size_t(c)] = true;
    for (size_t i = 0; i < model.nodes.size(); ++i)
      if (!isChild[i]) visit(int(i), glm::mat4(1.0f), 0);
  }
  if (scene.triangles.empty()) throw std::runtime_error(path + ": the scene has no triangles");
  return scene;
}

}  // namespace

SceneMesh loadGltfScene(const std::string& path) {
  try {
    return loadGltfSceneUnchecked(path);
  } catch (const std::runtime_error&) {
    throw;                             // ours name the file and the field
  } catch (const std::exception& e) {  // a library's own (tinygltf, the standard library): give it the file
    throw std::runtime_error(path + ": malformed glTF (" + e.what() + ")");
  }
}

}  // namespace splatrel
