#pragma once
// Real spherical-harmonics basis (graphdeco ordering, degree 0..3), for float (the host half of the SH gradient)
// and double (the CPU reference renderer). shaders/common.glsl has the same function for the kernels.

namespace splatrel {

// SH constants of degree 0..3.
struct ShConstants {
  static constexpr double C0 = 0.28209479177387814, C1 = 0.4886025119029199;
  static constexpr double C2[5] = {1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396};
  static constexpr double C3[7] = {-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154,
                                   -0.4570457994644658, 1.445305721320277, -0.5900435899266435};
};

// Basis values Y[0..15] for the unit direction (x, y, z); zero above `degree`.
template <typename T>
void shBasis(T x, T y, T z, int degree, T Y[16]) {
  using K = ShConstants;
  for (int i = 0; i < 16; ++i) Y[i] = T(0);
  Y[0] = T(K::C0);
  if (degree < 1) return;
  Y[1] = -T(K::C1) * y;
  Y[2] = T(K::C1) * z;
  Y[3] = -T(K::C1) * x;
  if (degree < 2) return;
  const T xx = x * x, yy = y * y, zz = z * z;
  Y[4] = T(K::C2[0]) * x * y;
  Y[5] = T(K::C2[1]) * y * z;
  Y[6] = T(K::C2[2]) * (T(2) * zz - xx - yy);
  Y[7] = T(K::C2[3]) * x * z;
  Y[8] = T(K::C2[4]) * (xx - yy);
  if (degree < 3) return;
  Y[9] = T(K::C3[0]) * y * (T(3) * xx - yy);
  Y[10] = T(K::C3[1]) * x * y * z;
  Y[11] = T(K::C3[2]) * y * (T(4) * zz - xx - yy);
  Y[12] = T(K::C3[3]) * z * (T(2) * zz - T(3) * xx - T(3) * yy);
  Y[13] = T(K::C3[4]) * x * (T(4) * zz - xx - yy);
  Y[14] = T(K::C3[5]) * z * (xx - yy);
  Y[15] = T(K::C3[6]) * x * (xx - T(3) * yy);
}

}  // namespace splatrel
