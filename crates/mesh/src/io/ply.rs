//! PLY reader: ASCII, binary little- and big-endian; any scalar type for positions; any
//! integer type for face lists (count and items); `vertex_indices` or `vertex_index`.
//!
//! Our own rather than `ply-rs-bw`: that crate builds a `HashMap<String, Property>` per
//! element (an allocation per vertex and per face, several times slower on the 100k-face
//! meshes we read), and its errors do not say which element is broken. This reader needs
//! only `x`, `y`, `z` and the face list, skips every other element and property by type,
//! and reports the element index (binary) or line (ASCII) of a problem.

use super::text::{parse_f64, show, tokens, Lines};
use super::RawRead;
use crate::error::{Location, MeshError, Problem};
use crate::TriMesh;

/// A PLY scalar type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(t: &[u8]) -> Option<Scalar> {
        Some(match t {
            b"char" | b"int8" => Scalar::I8,
            b"uchar" | b"uint8" => Scalar::U8,
            b"short" | b"int16" => Scalar::I16,
            b"ushort" | b"uint16" => Scalar::U16,
            b"int" | b"int32" => Scalar::I32,
            b"uint" | b"uint32" => Scalar::U32,
            b"float" | b"float32" => Scalar::F32,
            b"double" | b"float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }
}

#[derive(Debug)]
enum PropKind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug)]
struct Prop {
    name: Vec<u8>,
    kind: PropKind,
}

#[derive(Debug)]
struct Element {
    name: Vec<u8>,
    count: usize,
    props: Vec<Prop>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Ascii,
    Le,
    Be,
}

/// What each element means to us.
enum Role {
    /// Vertex element: indices of the x, y, z properties.
    Vertex([usize; 3]),
    /// Face element: index of the index-list property.
    Face(usize),
    Skip,
}

/// Reads a PLY file from bytes.
pub(crate) fn read(data: &[u8]) -> Result<RawRead, MeshError> {
    if data.trim_ascii().is_empty() {
        return Err(MeshError::at(Location::File, Problem::Empty));
    }
    let mut lines = Lines::new(data);
    let (encoding, elements) = parse_header(&mut lines)?;
    let header_lines = lines.line_number();
    let body = &data[lines.offset()..];

    let mut roles = Vec::with_capacity(elements.len());
    let mut have_vertex = false;
    let mut have_face = false;
    for e in &elements {
        let role = match e.name.as_slice() {
            b"vertex" if !have_vertex => {
                have_vertex = true;
                let mut xyz = [usize::MAX; 3];
                for (i, p) in e.props.iter().enumerate() {
                    let slot = match p.name.as_slice() {
                        b"x" => 0,
                        b"y" => 1,
                        b"z" => 2,
                        _ => continue,
                    };
                    if !matches!(p.kind, PropKind::Scalar(_)) {
                        return Err(MeshError::at(
                            Location::Header,
                            Problem::Syntax(format!(
                                "vertex property '{}' is a list",
                                show(&p.name)
                            )),
                        ));
                    }
                    xyz[slot] = i;
                }
                if xyz.contains(&usize::MAX) {
                    return Err(MeshError::at(
                        Location::Header,
                        Problem::Syntax("vertex element lacks an x, y or z property".into()),
                    ));
                }
                Role::Vertex(xyz)
            }
            b"face" if !have_face => {
                have_face = true;
                let idx = e
                    .props
                    .iter()
                    .position(|p| matches!(p.name.as_slice(), b"vertex_indices" | b"vertex_index"));
                let Some(idx) = idx else {
                    return Err(MeshError::at(
                        Location::Header,
                        Problem::Syntax(
                            "face element lacks a vertex_indices / vertex_index list".into(),
                        ),
                    ));
                };
                match e.props[idx].kind {
                    PropKind::List { count, item } if count.is_integer() && item.is_integer() => {}
                    _ => {
                        return Err(MeshError::at(
                            Location::Header,
                            Problem::Syntax("face vertex list must be a list of integers".into()),
                        ))
                    }
                }
                Role::Face(idx)
            }
            _ => Role::Skip,
        };
        roles.push(role);
    }
    if !have_vertex {
        return Err(MeshError::at(
            Location::Header,
            Problem::Syntax("no vertex element".into()),
        ));
    }
    // No face element, or one with no faces: a point cloud (`load` refuses it as "no faces").
    let point_cloud = !elements
        .iter()
        .zip(&roles)
        .any(|(e, r)| matches!(r, Role::Face(_)) && e.count > 0);

    let mut out = Out {
        positions: Vec::new(),
        faces: Vec::new(),
        read: RawRead::default(),
        poly: Vec::new(),
    };
    match encoding {
        Encoding::Ascii => read_ascii(body, header_lines, &elements, &roles, &mut out)?,
        Encoding::Le => read_binary::<false>(body, &elements, &roles, &mut out)?,
        Encoding::Be => read_binary::<true>(body, &elements, &roles, &mut out)?,
    }
    let mut read = out.read;
    read.mesh = TriMesh::new(out.positions, out.faces);
    read.point_cloud = point_cloud;
    Ok(read)
}

struct Out {
    positions: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
    read: RawRead,
    poly: Vec<u32>,
}

fn parse_header(lines: &mut Lines<'_>) -> Result<(Encoding, Vec<Element>), MeshError> {
    let hdr = |n: usize, m: String| MeshError::syntax_line(n, m);
    match lines.next() {
        Some((_, l)) if l.trim_ascii() == b"ply" => {}
        _ => return Err(hdr(1, "not a PLY file (first line is not 'ply')".into())),
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    for (n, line) in lines.by_ref() {
        let mut t = tokens(line);
        let Some(kw) = t.next() else { continue };
        match kw {
            b"comment" | b"obj_info" => {}
            b"format" => {
                encoding = Some(match t.next() {
                    Some(b"ascii") => Encoding::Ascii,
                    Some(b"binary_little_endian") => Encoding::Le,
                    Some(b"binary_big_endian") => Encoding::Be,
                    other => {
                        return Err(hdr(
                            n,
                            format!("unknown PLY format '{}'", show(other.unwrap_or_default())),
                        ))
                    }
                });
            }
            b"element" => {
                let name = t
                    .next()
                    .ok_or_else(|| hdr(n, "element without a name".into()))?;
                let ctok = t.next().unwrap_or_default();
                let count = super::text::parse_usize(ctok)
                    .ok_or_else(|| hdr(n, format!("bad element count '{}'", show(ctok))))?;
                elements.push(Element {
                    name: name.to_vec(),
                    count,
                    props: Vec::new(),
                });
            }
            b"property" => {
                let Some(e) = elements.last_mut() else {
                    return Err(hdr(n, "property before any element".into()));
                };
                let ty = t.next().unwrap_or_default();
                let bad_type = |x: &[u8]| hdr(n, format!("unknown property type '{}'", show(x)));
                let kind = if ty == b"list" {
                    let c = t.next().unwrap_or_default();
                    let i = t.next().unwrap_or_default();
                    PropKind::List {
                        count: Scalar::parse(c).ok_or_else(|| bad_type(c))?,
                        item: Scalar::parse(i).ok_or_else(|| bad_type(i))?,
                    }
                } else {
                    PropKind::Scalar(Scalar::parse(ty).ok_or_else(|| bad_type(ty))?)
                };
                let name = t
                    .next()
                    .ok_or_else(|| hdr(n, "property without a name".into()))?;
                e.props.push(Prop {
                    name: name.to_vec(),
                    kind,
                });
            }
            b"end_header" => {
                let enc =
                    encoding.ok_or_else(|| hdr(n, "no 'format' line in the header".into()))?;
                return Ok((enc, elements));
            }
            other => {
                return Err(hdr(
                    n,
                    format!("unexpected '{}' in the PLY header", show(other)),
                ))
            }
        }
    }
    Err(MeshError::at(
        Location::Header,
        Problem::Truncated("the header has no 'end_header'".into()),
    ))
}

fn push_face(out: &mut Out, loc: impl Fn() -> Location) -> Result<(), MeshError> {
    let nv = out.positions.len();
    if let Some(&bad) = out.poly.iter().find(|&&i| i as usize >= nv) {
        return Err(MeshError::at(
            loc(),
            Problem::IndexOutOfRange {
                index: bad as i64,
                vertices: nv,
            },
        ));
    }
    let poly = std::mem::take(&mut out.poly);
    super::fan(&poly, &mut out.faces, &mut out.read);
    out.poly = poly;
    Ok(())
}

fn read_ascii(
    body: &[u8],
    header_lines: usize,
    elements: &[Element],
    roles: &[Role],
    out: &mut Out,
) -> Result<(), MeshError> {
    let mut lines = Lines::new(body).filter(|(_, l)| !l.trim_ascii().is_empty());
    let mut last = header_lines;
    for (e, role) in elements.iter().zip(roles) {
        if let Role::Vertex(_) = role {
            out.positions.reserve(e.count.min(body.len() / 6));
        }
        for k in 0..e.count {
            let Some((n, line)) = lines.next() else {
                return Err(MeshError::line(
                    last,
                    Problem::CountMismatch {
                        what: if matches!(role, Role::Face(_)) {
                            "faces"
                        } else {
                            "vertices"
                        },
                        header: e.count,
                        found: k,
                    },
                ));
            };
            let n = n + header_lines;
            last = n;
            let mut t = tokens(line);
            let mut p = [0.0f64; 3];
            out.poly.clear();
            for (pi, prop) in e.props.iter().enumerate() {
                let mut next_num = || -> Result<f64, MeshError> {
                    let tok = t.next().ok_or_else(|| {
                        MeshError::syntax_line(n, format!("{} {k}: too few values", show(&e.name)))
                    })?;
                    parse_f64(tok).ok_or_else(|| {
                        MeshError::syntax_line(n, format!("bad number '{}'", show(tok)))
                    })
                };
                match prop.kind {
                    PropKind::Scalar(_) => {
                        let v = next_num()?;
                        if let Role::Vertex(xyz) = role {
                            if let Some(slot) = xyz.iter().position(|&i| i == pi) {
                                p[slot] = v;
                            }
                        }
                    }
                    PropKind::List { .. } => {
                        let c = next_num()?;
                        if !(c >= 0.0 && c.fract() == 0.0 && c <= line.len() as f64) {
                            return Err(MeshError::syntax_line(n, format!("bad list length {c}")));
                        }
                        let mine = matches!(role, Role::Face(i) if *i == pi);
                        for _ in 0..c as usize {
                            let v = next_num()?;
                            if mine {
                                if !(v >= 0.0 && v.fract() == 0.0) {
                                    return Err(MeshError::line(
                                        n,
                                        Problem::IndexOutOfRange {
                                            index: v as i64,
                                            vertices: out.positions.len(),
                                        },
                                    ));
                                }
                                out.poly.push(v.min(u32::MAX as f64) as u32);
                            }
                        }
                    }
                }
            }
            match role {
                Role::Vertex(_) => {
                    if p.iter().any(|x| !x.is_finite()) {
                        return Err(MeshError::line(n, Problem::NonFinite));
                    }
                    out.positions.push(p);
                }
                Role::Face(_) => push_face(out, || Location::Line(n))?,
                Role::Skip => {}
            }
        }
    }
    Ok(())
}

/// Reads one scalar of type `s` at `*pos`, advancing; `None` at the end of the data.
#[inline]
fn read_scalar<const BE: bool>(data: &[u8], pos: &mut usize, s: Scalar) -> Option<f64> {
    let n = s.size();
    let b = data.get(*pos..*pos + n)?;
    *pos += n;
    macro_rules! num {
        ($t:ty) => {{
            let a: [u8; std::mem::size_of::<$t>()] = b.try_into().ok()?;
            if BE {
                <$t>::from_be_bytes(a) as f64
            } else {
                <$t>::from_le_bytes(a) as f64
            }
        }};
    }
    Some(match s {
        Scalar::I8 => num!(i8),
        Scalar::U8 => num!(u8),
        Scalar::I16 => num!(i16),
        Scalar::U16 => num!(u16),
        Scalar::I32 => num!(i32),
        Scalar::U32 => num!(u32),
        Scalar::F32 => num!(f32),
        Scalar::F64 => num!(f64),
    })
}

fn read_binary<const BE: bool>(
    body: &[u8],
    elements: &[Element],
    roles: &[Role],
    out: &mut Out,
) -> Result<(), MeshError> {
    let mut pos = 0usize;
    for (e, role) in elements.iter().zip(roles) {
        let name = show(&e.name);
        let truncated = |k: usize| {
            MeshError::element(
                &name,
                k,
                Problem::Truncated(format!("header says {} {name} elements", e.count)),
            )
        };
        let min_size: usize = e
            .props
            .iter()
            .map(|p| match p.kind {
                PropKind::Scalar(s) => s.size(),
                PropKind::List { count, .. } => count.size(),
            })
            .sum();
        if e.props.is_empty() {
            // No bytes per element: nothing to read, whatever the count (a loop over a
            // count of 2^64 - 1 would never end).
            continue;
        }
        let room = (body.len() - pos.min(body.len())) / min_size.max(1);
        if e.count > room && min_size > 0 {
            return Err(truncated(room));
        }
        if let Role::Vertex(_) = role {
            out.positions.reserve(e.count);
        }
        for k in 0..e.count {
            let mut p = [0.0f64; 3];
            out.poly.clear();
            for (pi, prop) in e.props.iter().enumerate() {
                match prop.kind {
                    PropKind::Scalar(s) => {
                        let v = read_scalar::<BE>(body, &mut pos, s).ok_or_else(|| truncated(k))?;
                        if let Role::Vertex(xyz) = role {
                            if let Some(slot) = xyz.iter().position(|&i| i == pi) {
                                p[slot] = v;
                            }
                        }
                    }
                    PropKind::List { count, item } => {
                        let c =
                            read_scalar::<BE>(body, &mut pos, count).ok_or_else(|| truncated(k))?;
                        if c < 0.0 {
                            return Err(MeshError::element(
                                &name,
                                k,
                                Problem::Syntax(format!("negative list length {c}")),
                            ));
                        }
                        let c = c as usize;
                        let mine = matches!(role, Role::Face(i) if *i == pi);
                        if !mine {
                            pos = pos
                                .checked_add(c.saturating_mul(item.size()))
                                .filter(|&p| p <= body.len())
                                .ok_or_else(|| truncated(k))?;
                            continue;
                        }
                        for _ in 0..c {
                            let v = read_scalar::<BE>(body, &mut pos, item)
                                .ok_or_else(|| truncated(k))?;
                            if v < 0.0 {
                                return Err(MeshError::element(
                                    &name,
                                    k,
                                    Problem::IndexOutOfRange {
                                        index: v as i64,
                                        vertices: out.positions.len(),
                                    },
                                ));
                            }
                            out.poly.push(v.min(u32::MAX as f64) as u32);
                        }
                    }
                }
            }
            match role {
                Role::Vertex(_) => {
                    if p.iter().any(|x| !x.is_finite()) {
                        return Err(MeshError::element(&name, k, Problem::NonFinite));
                    }
                    out.positions.push(p);
                }
                Role::Face(_) => push_face(out, || Location::Element {
                    name: name.clone(),
                    index: k,
                })?,
                Role::Skip => {}
            }
        }
    }
    Ok(())
}
