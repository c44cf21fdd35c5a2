//! The mesh and a Gmsh MSH 4.1 reader (ASCII and binary).
//!
//! Read sections: `$MeshFormat`, `$PhysicalNames`, `$Entities`, `$Nodes`,
//! `$Elements`; any other section is skipped. Volume elements hex8 (type
//! 5), hex20 (17), tet4 (4), tet10 (11) are kept; surface elements tri3
//! (2), tri6 (9), quad4 (3), quad8 (16) are kept for boundary groups; points
//! and lines are skipped; anything else is an error naming the type.
//! Physical groups are attached to entities (`$Entities`) and named in
//! `$PhysicalNames`. Every error names the file, the line (and byte offset)
//! and what was expected. Counts read from a file are checked against the
//! bytes left before anything is allocated.

use std::collections::HashMap;
use std::path::Path;

use super::element::{ElementKind, FaceKind, MAX_FACE_NODES, MAX_NODES};
use super::FemError;

/// A volume element: type, node indices (Gmsh order; the first
/// `kind.node_count()` entries are used) and the geometric entity it
/// belongs to (which carries the physical groups).
#[derive(Clone, Debug)]
pub struct Element {
    pub kind: ElementKind,
    pub nodes: [usize; MAX_NODES],
    pub entity: i32,
}

impl Element {
    /// The node indices actually used.
    pub fn nodes(&self) -> &[usize] {
        &self.nodes[..self.kind.node_count()]
    }
}

/// A surface element of a physical surface group.
#[derive(Clone, Debug)]
pub struct SurfaceElement {
    pub kind: FaceKind,
    pub nodes: [usize; MAX_FACE_NODES],
    pub entity: i32,
}

impl SurfaceElement {
    pub fn nodes(&self) -> &[usize] {
        &self.nodes[..self.kind.node_count()]
    }
}

/// A named physical group.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PhysicalGroup {
    pub dim: i32,
    pub tag: i32,
    pub name: String,
}

/// An unstructured 3D mesh.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Where it came from (file name, or a description for generated meshes).
    pub source: String,
    /// Node coordinates (m).
    pub nodes: Vec<[f64; 3]>,
    pub elements: Vec<Element>,
    pub surfaces: Vec<SurfaceElement>,
    pub groups: Vec<PhysicalGroup>,
    /// Physical tags of each entity, keyed by (dimension, entity tag).
    pub entity_groups: HashMap<(i32, i32), Vec<i32>>,
}

impl Mesh {
    /// Read a Gmsh MSH 4.1 file (ASCII or binary).
    pub fn read_msh(path: &Path) -> Result<Mesh, FemError> {
        let data = crate::io::read_capped(path, crate::io::MAX_MESH_BYTES)
            .map_err(|e| FemError::BadInput(format!("mesh file: {e}")))?;
        parse_msh(&data, &path.display().to_string())
    }

    /// Number of degrees of freedom (3 per node).
    pub fn dof_count(&self) -> usize {
        3 * self.nodes.len()
    }

    /// Physical tag of a group of dimension `dim` named `name` (a bare
    /// number is also accepted as a tag).
    pub fn group_tag(&self, dim: i32, name: &str) -> Option<i32> {
        self.groups
            .iter()
            .find(|g| g.dim == dim && g.name == name)
            .map(|g| g.tag)
            .or_else(|| {
                let tag: i32 = name.parse().ok()?;
                self.entity_groups
                    .iter()
                    .any(|(k, v)| k.0 == dim && v.contains(&tag))
                    .then_some(tag)
            })
    }

    fn in_group(&self, dim: i32, entity: i32, tag: i32) -> bool {
        self.entity_groups
            .get(&(dim, entity))
            .is_some_and(|t| t.contains(&tag))
    }

    fn names(&self, dim: i32) -> String {
        let v: Vec<&str> = self
            .groups
            .iter()
            .filter(|g| g.dim == dim)
            .map(|g| g.name.as_str())
            .collect();
        if v.is_empty() {
            "none".to_owned()
        } else {
            v.join(", ")
        }
    }

    /// Indices of the volume elements of physical volume group `name`.
    pub fn volume_group(&self, name: &str) -> Result<Vec<usize>, FemError> {
        let tag = self.group_tag(3, name).ok_or_else(|| {
            FemError::BadInput(format!(
                "{}: no physical volume group '{name}' (volume groups: {})",
                self.source,
                self.names(3)
            ))
        })?;
        Ok((0..self.elements.len())
            .filter(|&e| self.in_group(3, self.elements[e].entity, tag))
            .collect())
    }

    /// Indices of the surface elements of physical surface group `name`.
    pub fn surface_group(&self, name: &str) -> Result<Vec<usize>, FemError> {
        let tag = self.group_tag(2, name).ok_or_else(|| {
            FemError::BadInput(format!(
                "{}: no physical surface group '{name}' (surface groups: {})",
                self.source,
                self.names(2)
            ))
        })?;
        Ok((0..self.surfaces.len())
            .filter(|&s| self.in_group(2, self.surfaces[s].entity, tag))
            .collect())
    }

    /// Sorted, deduplicated node indices of a surface group.
    pub fn surface_group_nodes(&self, name: &str) -> Result<Vec<usize>, FemError> {
        let mut v: Vec<usize> = self
            .surface_group(name)?
            .into_iter()
            .flat_map(|s| self.surfaces[s].nodes().to_vec())
            .collect();
        v.sort_unstable();
        v.dedup();
        Ok(v)
    }
}

/// Maximum number of items of any one kind accepted from a file.
const MAX_COUNT: u64 = 200_000_000;

/// Byte cursor over an MSH file with line-aware error messages.
struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
    file: &'a str,
    binary: bool,
}

impl<'a> Cursor<'a> {
    fn line_number(&self, pos: usize) -> usize {
        1 + self.data[..pos.min(self.data.len())]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
    }

    fn error_at(&self, pos: usize, what: &str) -> FemError {
        FemError::BadInput(format!(
            "{}: line {} (byte {}): {what}",
            self.file,
            self.line_number(pos),
            pos
        ))
    }

    fn skip_ws(&mut self) {
        while self.pos < self.data.len() && self.data[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    /// The next line (without its end-of-line), or `None` at end of file.
    fn line(&mut self) -> Option<&'a str> {
        if self.pos >= self.data.len() {
            return None;
        }
        let start = self.pos;
        let end = self.data[start..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(self.data.len(), |i| start + i);
        self.pos = (end + 1).min(self.data.len().max(end));
        let raw = &self.data[start..end];
        Some(
            std::str::from_utf8(raw)
                .unwrap_or("<non-text bytes>")
                .trim_end_matches('\r'),
        )
    }

    fn token(&mut self, expected: &str) -> Result<(&'a str, usize), FemError> {
        self.skip_ws();
        let start = self.pos;
        while self.pos < self.data.len() && !self.data[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        if start == self.pos {
            return Err(self.error_at(start, &format!("expected {expected}, found end of file")));
        }
        let tok = std::str::from_utf8(&self.data[start..self.pos]).map_err(|_| {
            self.error_at(start, &format!("expected {expected}, found non-text bytes"))
        })?;
        Ok((tok, start))
    }

    fn parse_token<T: std::str::FromStr>(&mut self, expected: &str) -> Result<T, FemError> {
        let (tok, at) = self.token(expected)?;
        tok.parse()
            .map_err(|_| self.error_at(at, &format!("expected {expected}, found '{tok}'")))
    }

    fn bytes<const N: usize>(&mut self, expected: &str) -> Result<[u8; N], FemError> {
        if self.pos + N > self.data.len() {
            return Err(self.error_at(self.pos, &format!("expected {expected}, found end of file")));
        }
        let mut b = [0u8; N];
        b.copy_from_slice(&self.data[self.pos..self.pos + N]);
        self.pos += N;
        Ok(b)
    }

    /// An `int` (4 bytes in binary files).
    fn int(&mut self, expected: &str) -> Result<i32, FemError> {
        if self.binary {
            Ok(i32::from_le_bytes(self.bytes::<4>(expected)?))
        } else {
            self.parse_token(expected)
        }
    }

    /// A `size_t` (8 bytes in binary files).
    fn size(&mut self, expected: &str) -> Result<u64, FemError> {
        if self.binary {
            Ok(u64::from_le_bytes(self.bytes::<8>(expected)?))
        } else {
            self.parse_token(expected)
        }
    }

    fn float(&mut self, expected: &str) -> Result<f64, FemError> {
        let at = self.pos;
        let v = if self.binary {
            f64::from_le_bytes(self.bytes::<8>(expected)?)
        } else {
            self.parse_token(expected)?
        };
        if !v.is_finite() {
            return Err(self.error_at(
                at,
                &format!("expected {expected}, found a non-finite number"),
            ));
        }
        Ok(v)
    }

    /// A count of items, each made of `numbers` numbers taking at least
    /// `binary_bytes` in a binary file (2 bytes per number in ASCII).
    fn count(
        &mut self,
        expected: &str,
        numbers: usize,
        binary_bytes: usize,
    ) -> Result<usize, FemError> {
        let at = self.pos;
        let n = self.size(expected)?;
        let min_bytes = if self.binary {
            binary_bytes
        } else {
            2 * numbers
        };
        let left = (self.data.len() - self.pos) as u64;
        if n > MAX_COUNT || n.saturating_mul(min_bytes as u64) > left {
            return Err(self.error_at(
                at,
                &format!(
                    "{expected} = {n} is more than the {left} remaining bytes of the file can hold"
                ),
            ));
        }
        Ok(n as usize)
    }

    /// Expect the `$EndName` line (after optional whitespace).
    fn expect_end(&mut self, name: &str) -> Result<(), FemError> {
        self.skip_ws();
        let at = self.pos;
        let line = self.line().unwrap_or("");
        if line.trim() != format!("$End{name}") {
            return Err(self.error_at(
                at,
                &format!("expected '$End{name}', found '{}'", short(line)),
            ));
        }
        Ok(())
    }
}

fn short(s: &str) -> String {
    s.chars().take(40).collect()
}

/// Nodes of a Gmsh element type, and what we do with it.
enum GmshType {
    Volume(ElementKind),
    Surface(FaceKind),
    Skip(usize),
}

fn gmsh_type(t: i32) -> Option<GmshType> {
    Some(match t {
        5 => GmshType::Volume(ElementKind::Hex8),
        17 => GmshType::Volume(ElementKind::Hex20),
        4 => GmshType::Volume(ElementKind::Tet4),
        11 => GmshType::Volume(ElementKind::Tet10),
        2 => GmshType::Surface(FaceKind::Tri3),
        9 => GmshType::Surface(FaceKind::Tri6),
        3 => GmshType::Surface(FaceKind::Quad4),
        16 => GmshType::Surface(FaceKind::Quad8),
        15 => GmshType::Skip(1),
        1 => GmshType::Skip(2),
        8 => GmshType::Skip(3),
        26 => GmshType::Skip(4),
        _ => return None,
    })
}

/// Parse the bytes of an MSH 4.1 file; `file` names it in errors.
pub fn parse_msh(data: &[u8], file: &str) -> Result<Mesh, FemError> {
    let mut c = Cursor {
        data,
        pos: 0,
        file,
        binary: false,
    };
    let mut mesh = Mesh {
        source: file.to_owned(),
        ..Mesh::default()
    };
    let mut node_index: HashMap<u64, usize> = HashMap::new();
    let mut seen_format = false;
    loop {
        c.skip_ws();
        let at = c.pos;
        let Some(header) = c.line() else { break };
        let header = header.trim();
        if !header.starts_with('$') {
            return Err(c.error_at(
                at,
                &format!(
                    "expected a section header like '$Nodes', found '{}'",
                    short(header)
                ),
            ));
        }
        let name = &header[1..];
        if !seen_format && name != "MeshFormat" {
            return Err(c.error_at(at, "expected '$MeshFormat' as the first section"));
        }
        match name {
            "MeshFormat" => {
                read_format(&mut c)?;
                seen_format = true;
            }
            "PhysicalNames" => read_physical_names(&mut c, &mut mesh)?,
            "Entities" => read_entities(&mut c, &mut mesh)?,
            "Nodes" => read_nodes(&mut c, &mut mesh, &mut node_index)?,
            "Elements" => read_elements(&mut c, &mut mesh, &node_index)?,
            _ => {
                let end = format!("\n$End{name}");
                let rest = &data[c.pos.saturating_sub(1)..];
                let off = rest
                    .windows(end.len())
                    .position(|w| w == end.as_bytes())
                    .ok_or_else(|| {
                        c.error_at(at, &format!("section '${name}' has no '$End{name}'"))
                    })?;
                c.pos = c.pos.saturating_sub(1) + off + 1;
                c.line();
                continue;
            }
        }
        c.expect_end(name)?;
    }
    if !seen_format {
        return Err(FemError::BadInput(format!(
            "{file}: empty file, expected '$MeshFormat'"
        )));
    }
    if mesh.nodes.is_empty() || mesh.elements.is_empty() {
        return Err(FemError::BadInput(format!(
            "{file}: expected $Nodes and $Elements with at least one volume element (hex8, hex20, tet4, tet10)"
        )));
    }
    Ok(mesh)
}

fn read_format(c: &mut Cursor<'_>) -> Result<(), FemError> {
    let at = c.pos;
    let line = c.line().unwrap_or("");
    let f: Vec<&str> = line.split_whitespace().collect();
    if f.len() != 3 || f[0] != "4.1" {
        return Err(c.error_at(
            at,
            &format!("expected 'version file-type data-size' with version 4.1, found '{}' (save as MSH 4.1: gmsh -format msh41)", short(line)),
        ));
    }
    if f[2] != "8" {
        return Err(c.error_at(at, &format!("expected data-size 8, found '{}'", f[2])));
    }
    match f[1] {
        "0" => {}
        "1" => {
            c.binary = true;
            let at = c.pos;
            let one = c.int("the binary endianness marker 1")?;
            if one != 1 {
                return Err(c.error_at(at, "expected endianness marker 1 (little-endian file)"));
            }
        }
        other => return Err(c.error_at(at, &format!("expected file-type 0 or 1, found '{other}'"))),
    }
    Ok(())
}

fn read_physical_names(c: &mut Cursor<'_>, mesh: &mut Mesh) -> Result<(), FemError> {
    let binary = std::mem::replace(&mut c.binary, false); // always ASCII
    let n = c.count("number of physical names", 3, 6)?;
    for _ in 0..n {
        let dim = c.int("physical dimension")?;
        let tag = c.int("physical tag")?;
        c.skip_ws();
        let at = c.pos;
        let line = c.line().unwrap_or("").trim();
        if line.len() < 2 || !line.starts_with('"') || !line.ends_with('"') {
            return Err(c.error_at(
                at,
                &format!("expected a quoted physical name, found '{}'", short(line)),
            ));
        }
        mesh.groups.push(PhysicalGroup {
            dim,
            tag,
            name: line[1..line.len() - 1].to_owned(),
        });
    }
    c.binary = binary;
    Ok(())
}

fn read_entities(c: &mut Cursor<'_>, mesh: &mut Mesh) -> Result<(), FemError> {
    let mut counts = [0usize; 4];
    for (dim, n) in counts.iter_mut().enumerate() {
        *n = c.count(&format!("number of dimension-{dim} entities"), 5, 4)?;
    }
    for (dim, &n) in counts.iter().enumerate() {
        for _ in 0..n {
            let tag = c.int("entity tag")?;
            let coords = if dim == 0 { 3 } else { 6 };
            for _ in 0..coords {
                c.float("entity bounding-box coordinate")?;
            }
            let np = c.count("number of physical tags", 1, 4)?;
            let mut tags = Vec::with_capacity(np);
            for _ in 0..np {
                tags.push(c.int("physical tag")?);
            }
            if dim > 0 {
                let nb = c.count("number of bounding entities", 1, 4)?;
                for _ in 0..nb {
                    c.int("bounding entity tag")?;
                }
            }
            mesh.entity_groups.insert((dim as i32, tag), tags);
        }
    }
    Ok(())
}

fn read_nodes(
    c: &mut Cursor<'_>,
    mesh: &mut Mesh,
    index: &mut HashMap<u64, usize>,
) -> Result<(), FemError> {
    let blocks = c.count("number of node entity blocks", 4, 20)?;
    let total = c.count("number of nodes", 4, 32)?;
    c.size("minimum node tag")?;
    c.size("maximum node tag")?;
    mesh.nodes.reserve(total);
    index.reserve(total);
    let mut tags = Vec::new();
    for _ in 0..blocks {
        c.int("entity dimension")?;
        c.int("entity tag")?;
        let at = c.pos;
        let parametric = c.int("parametric flag 0")?;
        if parametric != 0 {
            return Err(c.error_at(at, "expected parametric flag 0 (parametric nodes are not supported; export without SaveParametric)"));
        }
        let n = c.count("number of nodes in block", 4, 32)?;
        tags.clear();
        for _ in 0..n {
            tags.push(c.size("node tag")?);
        }
        for &tag in &tags {
            let at = c.pos;
            let x = [c.float("node x")?, c.float("node y")?, c.float("node z")?];
            if index.insert(tag, mesh.nodes.len()).is_some() {
                return Err(c.error_at(at, &format!("node tag {tag} appears twice")));
            }
            mesh.nodes.push(x);
        }
    }
    if mesh.nodes.len() != total {
        return Err(c.error_at(
            c.pos,
            &format!(
                "expected {total} nodes in total, found {}",
                mesh.nodes.len()
            ),
        ));
    }
    Ok(())
}

fn read_elements(
    c: &mut Cursor<'_>,
    mesh: &mut Mesh,
    index: &HashMap<u64, usize>,
) -> Result<(), FemError> {
    let blocks = c.count("number of element entity blocks", 4, 20)?;
    c.count("number of elements", 2, 16)?;
    c.size("minimum element tag")?;
    c.size("maximum element tag")?;
    for _ in 0..blocks {
        let dim = c.int("entity dimension")?;
        let entity = c.int("entity tag")?;
        let at = c.pos;
        let etype = c.int("element type")?;
        let kind = gmsh_type(etype).ok_or_else(|| {
            c.error_at(
                at,
                &format!("unsupported element type {etype} (expected hex8=5, hex20=17, tet4=4, tet10=11; faces tri3=2, tri6=9, quad4=3, quad8=16)"),
            )
        })?;
        let nn = match kind {
            GmshType::Volume(k) => k.node_count(),
            GmshType::Surface(k) => k.node_count(),
            GmshType::Skip(n) => n,
        };
        let n = c.count("number of elements in block", nn + 1, 8 * (nn + 1))?;
        for _ in 0..n {
            c.size("element tag")?;
            let mut nodes = [0usize; MAX_NODES];
            for slot in nodes.iter_mut().take(nn) {
                let at = c.pos;
                let tag = c.size("element node tag")?;
                *slot = *index.get(&tag).ok_or_else(|| {
                    c.error_at(at, &format!("element refers to unknown node tag {tag}"))
                })?;
            }
            match kind {
                GmshType::Volume(kind) => mesh.elements.push(Element {
                    kind,
                    nodes,
                    entity,
                }),
                GmshType::Surface(kind) => {
                    let mut f = [0usize; MAX_FACE_NODES];
                    f.copy_from_slice(&nodes[..MAX_FACE_NODES]);
                    mesh.surfaces.push(SurfaceElement {
                        kind,
                        nodes: f,
                        entity,
                    });
                }
                GmshType::Skip(_) => {}
            }
        }
        let _ = dim;
    }
    Ok(())
}

/// A boundary face of a volume element: the element, the face's local
/// number in [`super::element::faces`], its type and its global nodes.
#[derive(Clone, Debug)]
pub struct Face {
    pub element: usize,
    pub local: usize,
    pub kind: FaceKind,
    pub nodes: [usize; MAX_FACE_NODES],
}

impl Face {
    pub fn nodes(&self) -> &[usize] {
        &self.nodes[..self.kind.node_count()]
    }
}

fn corner_key(nodes: &[usize]) -> [usize; 4] {
    let mut k = [usize::MAX; 4];
    k[..nodes.len()].copy_from_slice(nodes);
    k[..nodes.len()].sort_unstable();
    k
}

impl Mesh {
    /// Faces that belong to exactly one volume element, in element order.
    pub fn exterior_faces(&self) -> Vec<Face> {
        let mut count: HashMap<[usize; 4], u32> = HashMap::new();
        let mut all = Vec::new();
        for (e, el) in self.elements.iter().enumerate() {
            for (local, (kind, loc)) in super::element::faces(el.kind).iter().enumerate() {
                let mut nodes = [0usize; MAX_FACE_NODES];
                for (i, &l) in loc.iter().enumerate() {
                    nodes[i] = el.nodes[l];
                }
                let key = corner_key(&nodes[..kind.corner_count()]);
                *count.entry(key).or_insert(0) += 1;
                all.push((
                    key,
                    Face {
                        element: e,
                        local,
                        kind: *kind,
                        nodes,
                    },
                ));
            }
        }
        all.into_iter()
            .filter(|(k, _)| count[k] == 1)
            .map(|(_, f)| f)
            .collect()
    }

    /// Map the exterior faces by their sorted corner nodes, to match
    /// surface elements of the file with the faces of volume elements.
    pub fn exterior_face_index(faces: &[Face]) -> HashMap<[usize; 4], usize> {
        faces
            .iter()
            .enumerate()
            .map(|(i, f)| (corner_key(&f.nodes[..f.kind.corner_count()]), i))
            .collect()
    }

    /// Corner key of a surface element (sorted corner nodes).
    pub fn surface_key(s: &SurfaceElement) -> [usize; 4] {
        corner_key(&s.nodes[..s.kind.corner_count()])
    }
}
