// Consumer example: evaluates the paper's chain T_E_S = T_E_R * T_R_F * T_F_S with hp6glue::core and
// converts a Polhemus orientation to Motoman Rx, Ry, Rz.
#include <cmath>
#include <cstdio>
#include <hp6glue/rotation.hpp>
#include <hp6glue/transform.hpp>

int main() {
  using namespace hp6glue;
  const double deg = 3.14159265358979323846 / 180.0;
  FrameGraph cell;
  cell.set("F", "S", make_transform(polhemus_to_matrix(30 * deg, 0, 0), {1.0, 0.2, 0.8}));  // source on the floor
  cell.set("R", "F", make_transform(Eigen::Matrix3d::Identity(), {-0.5, 0.0, 0.0}));        // floor in the base
  cell.set("E", "R", make_transform(motoman_to_matrix(180 * deg, 0, 0), {0.0, 0.0, 1.2}));  // base in the flange
  const Eigen::Isometry3d T_E_S = cell.get("E", "S");
  const Eigen::Isometry3d expected = cell.get("E", "R") * cell.get("R", "F") * cell.get("F", "S");
  const double err = (T_E_S.matrix() - expected.matrix()).cwiseAbs().maxCoeff();
  const Eigen::Vector3d rxyz = matrix_to_motoman(polhemus_to_matrix(10 * deg, 20 * deg, 30 * deg)) / deg;
  std::printf("T_E_S translation: %.6f %.6f %.6f\n", T_E_S.translation().x(), T_E_S.translation().y(),
              T_E_S.translation().z());
  std::printf("Polhemus (10, 20, 30) deg -> Motoman Rx Ry Rz = %.6f %.6f %.6f deg\n", rxyz[0], rxyz[1], rxyz[2]);
  const bool ok =
      err < 1e-12 && std::abs(rxyz[0] - 30) < 1e-9 && std::abs(rxyz[1] - 20) < 1e-9 && std::abs(rxyz[2] - 10) < 1e-9;
  std::printf(ok ? "T_E_S ok\n" : "T_E_S MISMATCH\n");
  return ok ? 0 : 1;
}
