// Strip footing on a soil layer (half model, plane strain slice), hex8.
// Soil x in [0, 10] m, z in [-5, 0] m, slice y in [0, 1] m; the footing
// loads x in [0, 1] on the top; x = 0 is the symmetry plane.
// Physical groups: volume "soil"; surfaces "footing" (loaded top part),
// "ground" (free top), "bottom", "symmetry" (x = 0), "far" (x = 10),
// "front" (y = 0), "back" (y = 1).
// Generated with the installed gmsh (Debian gmsh 4.8.4):
//   gmsh -3 -format msh41 footing.geo -o footing.msh
B = 1.0; W = 10.0; D = 5.0; T = 1.0;
Point(1) = {0, 0, -D};
Point(2) = {B, 0, -D};
Point(3) = {W, 0, -D};
Point(4) = {W, 0, 0};
Point(5) = {B, 0, 0};
Point(6) = {0, 0, 0};
Line(1) = {1, 2};
Line(2) = {2, 3};
Line(3) = {3, 4};
Line(4) = {4, 5};
Line(5) = {5, 6};
Line(6) = {6, 1};
Line(7) = {2, 5};
Curve Loop(1) = {1, 7, 5, 6};
Plane Surface(1) = {1};
Curve Loop(2) = {2, 3, 4, -7};
Plane Surface(2) = {2};
Transfinite Curve {1, 5} = 5;
Transfinite Curve {2} = 13 Using Progression 1.2;
Transfinite Curve {4} = 13 Using Progression 1 / 1.2;
Transfinite Curve {6, 7, 3} = 11;
Transfinite Surface {1, 2};
Recombine Surface {1, 2};
a[] = Extrude {0, T, 0} { Surface{1}; Layers{1}; Recombine; };
b[] = Extrude {0, T, 0} { Surface{2}; Layers{1}; Recombine; };
// Extrude returns: [0] top (y = T), [1] volume, then one surface per curve of the loop
Physical Volume("soil") = {a[1], b[1]};
Physical Surface("front") = {1, 2};
Physical Surface("back") = {a[0], b[0]};
Physical Surface("bottom") = {a[2], b[2]};
Physical Surface("footing") = {a[4]};
Physical Surface("symmetry") = {a[5]};
Physical Surface("far") = {b[3]};
Physical Surface("ground") = {b[4]};
