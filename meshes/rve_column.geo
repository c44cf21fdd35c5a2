// Small soil column of the embedded FE2-DEM default (fexdem couple):
// 0.1 m x 0.1 m x 0.2 m, one hex8 element (8 Gauss points with
// full 2x2x2 integration, each holding a DEM RVE).
// Physical groups: volume "soil"; surfaces "bottom" (z = 0), "top"
// (z = H), "xmin" (x = 0) and "ymin" (y = 0): symmetry planes of a quarter
// of a column, "lateral" (x = L and y = L: the confined outer faces).
//   gmsh -3 -format msh41 rve_column.geo -o rve_column.msh
L = 0.1;
H = 0.2;
Point(1) = {0, 0, 0};
Point(2) = {L, 0, 0};
Point(3) = {L, L, 0};
Point(4) = {0, L, 0};
Line(1) = {1, 2};
Line(2) = {2, 3};
Line(3) = {3, 4};
Line(4) = {4, 1};
Curve Loop(1) = {1, 2, 3, 4};
Plane Surface(1) = {1};
Transfinite Curve {1, 2, 3, 4} = 2;
Transfinite Surface {1};
Recombine Surface {1};
out[] = Extrude {0, 0, H} { Surface{1}; Layers{1}; Recombine; };
Physical Volume("soil") = {out[1]};
Physical Surface("bottom") = {1};
Physical Surface("top") = {out[0]};
Physical Surface("ymin") = {out[2]};
Physical Surface("xmin") = {out[5]};
Physical Surface("lateral") = {out[3], out[4]};
