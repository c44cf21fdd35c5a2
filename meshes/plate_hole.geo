// Quarter of a plate with a circular hole (Kirsch problem), tet10.
// Plate 1 m x 1 m x 0.1 m with a hole of radius 0.2 m centred at the origin.
// Physical groups: volume "plate"; surfaces "hole", "left" (x = 0,
// symmetry), "bottom" (y = 0, symmetry), "right" (x = 1, loaded), "top"
// (y = 1), "front" (z = 0), "back" (z = 0.1).
// Generated with the installed gmsh (Debian gmsh 4.8.4):
//   gmsh -3 -format msh41 plate_hole.geo -o plate_hole.msh
SetFactory("OpenCASCADE");
W = 1.0; T = 0.1; R = 0.2;
Box(1) = {0, 0, 0, W, W, T};
Cylinder(2) = {0, 0, -0.1, 0, 0, T + 0.2, R};
BooleanDifference(3) = { Volume{1}; Delete; }{ Volume{2}; Delete; };
e = 1e-6;
Physical Volume("plate") = {3};
Physical Surface("hole") = Surface In BoundingBox {-e, -e, -e, R + e, R + e, T + e};
Physical Surface("left") = Surface In BoundingBox {-e, -e, -e, e, W + e, T + e};
Physical Surface("bottom") = Surface In BoundingBox {-e, -e, -e, W + e, e, T + e};
Physical Surface("right") = Surface In BoundingBox {W - e, -e, -e, W + e, W + e, T + e};
Physical Surface("top") = Surface In BoundingBox {-e, W - e, -e, W + e, W + e, T + e};
Physical Surface("front") = Surface In BoundingBox {-e, -e, -e, W + e, W + e, e};
Physical Surface("back") = Surface In BoundingBox {-e, -e, T - e, W + e, W + e, T + e};
Mesh.CharacteristicLengthMax = 0.1;
Mesh.ElementOrder = 2;
