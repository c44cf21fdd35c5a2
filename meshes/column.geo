// Soil column for triaxial tests: 1 m x 1 m x 2 m, hex8, 2 x 2 x 4 elements.
// Physical groups: volume "soil"; surfaces "bottom" (z = 0), "top" (z = 2),
// "lateral" (the four sides).
// Generated with the installed gmsh (Debian gmsh 4.8.4):
//   gmsh -3 -format msh41 column.geo -o column.msh
//   gmsh -3 -format msh41 -bin column.geo -o column_binary.msh
L = 1.0;
H = 2.0;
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
Transfinite Curve {1, 2, 3, 4} = 3;
Transfinite Surface {1};
Recombine Surface {1};
out[] = Extrude {0, 0, H} { Surface{1}; Layers{4}; Recombine; };
Physical Volume("soil") = {out[1]};
Physical Surface("bottom") = {1};
Physical Surface("top") = {out[0]};
Physical Surface("lateral") = {out[2], out[3], out[4], out[5]};
