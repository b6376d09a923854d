// Pressure potential of one tube sheet triangle (ALGORITHMS.md 1.4; paper sec. 3.3, eq. for p Vol).
//
// X: deformed corners as columns [x0 x1 x2] (3x3, mm). sign s = +1 for a top-sheet triangle, -1 for a
// bottom-sheet triangle (the bottom sheet is the oppositely oriented copy), so that summing s det(X)/6 over
// all tube triangles of both sheets gives the enclosed air volume (mm^3) for outward-oriented top faces.
// pressure p in MPa (N/mm^2); energy in N mm.
//
//   volume_element   = s det(X) / 6
//   pressure_element = -p s det(X) / 6
//   gradient of corner a = -(p s / 6) (x_b x x_c),            (a, b, c) a cyclic permutation of (0, 1, 2)
//   Hessian: zero diagonal 3x3 blocks; block (a, b) with b = a+1 mod 3 is (p s / 6) [x_c]_x and
//            block (b, a) = its transpose = -(p s / 6) [x_c]_x ([v]_x w = v x w).
// Gradient/Hessian ordering: (x0,y0,z0, x1,y1,z1, x2,y2,z2). Does not throw; no heap allocation.
#pragma once
#include "inflatable/core/types.hpp"

namespace inflatable::sheet {

double volume_element(const Mat3& X, double sign);

double pressure_element(const Mat3& X, double pressure, double sign, Vec9* grad, Mat9* hess);

// H += the Hessian of pressure_element (the assembly adds it to the membrane's without a temporary).
void add_pressure_hessian(const Mat3& X, double pressure, double sign, Mat9& H);

}  // namespace inflatable::sheet
