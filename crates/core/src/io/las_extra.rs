//! LAS "extra bytes" (LAS 1.4 R15 §2.5, the `LASF_Spec` VLR with record id 4): per-point
//! fields stored after a format's standard fields. The reader turns each described field
//! into a column; the LAS writer appends `score`, `weight` and `index` this way, so LAS
//! outputs carry what PLY outputs carry (PDAL, QGIS and CloudCompare read them).

use super::{Column, ScalarType};

/// One described field: its name, type and offset past the standard fields.
pub(crate) struct ExtraDim {
    pub(crate) name: String,
    pub(crate) ty: ScalarType,
    pub(crate) offset: usize,
}

/// The VLRs of a LAS file: (user id, record id, data) from the header's end to the points.
pub(crate) fn vlrs(d: &[u8], header_size: usize, count: u32, points_at: usize) -> Vec<(String, u16, &[u8])> {
    let mut out = Vec::new();
    let mut at = header_size;
    for _ in 0..count {
        if at + 54 > points_at.min(d.len()) {
            break;
        }
        let user = String::from_utf8_lossy(&d[at + 2..at + 18])
            .trim_end_matches('\0')
            .to_owned();
        let id = u16::from_le_bytes([d[at + 18], d[at + 19]]);
        let len = usize::from(u16::from_le_bytes([d[at + 20], d[at + 21]]));
        let Some(data) = d.get(at + 54..at + 54 + len) else {
            break;
        };
        out.push((user, id, data));
        at += 54 + len;
    }
    out
}

fn type_of(code: u8) -> Option<ScalarType> {
    Some(match code {
        1 => ScalarType::U8,
        2 => ScalarType::I8,
        3 => ScalarType::U16,
        4 => ScalarType::I16,
        5 => ScalarType::U32,
        6 => ScalarType::I32,
        7 => ScalarType::U64,
        8 => ScalarType::I64,
        9 => ScalarType::F32,
        10 => ScalarType::F64,
        _ => return None,
    })
}

fn code_of(ty: ScalarType) -> u8 {
    match ty {
        ScalarType::U8 => 1,
        ScalarType::I8 => 2,
        ScalarType::U16 => 3,
        ScalarType::I16 => 4,
        ScalarType::U32 => 5,
        ScalarType::I32 => 6,
        ScalarType::U64 => 7,
        ScalarType::I64 => 8,
        ScalarType::F32 => 9,
        ScalarType::F64 => 10,
    }
}

/// The fields an extra-bytes VLR describes (undocumented runs, type 0, are skipped over;
/// deprecated array types end the list).
pub(crate) fn parse(data: &[u8]) -> Vec<ExtraDim> {
    let mut out = Vec::new();
    let mut offset = 0;
    for e in data.chunks_exact(192) {
        let name = String::from_utf8_lossy(&e[4..36]).trim_end_matches('\0').to_owned();
        match (e[2], type_of(e[2])) {
            (0, _) => offset += usize::from(e[3]).max(1),
            (_, Some(ty)) => {
                out.push(ExtraDim { name, ty, offset });
                offset += ty.size();
            }
            _ => break,
        }
    }
    out
}

/// Renames described fields called like an added column to `input_NAME` (as the PLY
/// writer does), so the added ones are found by their names.
pub(crate) fn rename_clashes(data: &mut [u8], added: &[Column]) {
    for e in data.chunks_exact_mut(192) {
        let name = String::from_utf8_lossy(&e[4..36]).trim_end_matches('\0').to_owned();
        if added.iter().any(|c| c.name == name) {
            let new = format!("input_{name}");
            let b = new.as_bytes();
            e[4..36].fill(0);
            e[4..4 + b.len().min(32)].copy_from_slice(&b[..b.len().min(32)]);
        }
    }
}

/// Bytes the described fields take.
pub(crate) fn described_len(data: &[u8]) -> usize {
    let mut len = 0;
    for e in data.chunks_exact(192) {
        match (e[2], type_of(e[2])) {
            (0, _) => len += usize::from(e[3]).max(1),
            (_, Some(ty)) => len += ty.size(),
            _ => break,
        }
    }
    len
}

/// One 192-byte descriptor.
fn entry(name: &str, code: u8, options: u8) -> [u8; 192] {
    let mut e = [0u8; 192];
    e[2] = code;
    e[3] = options;
    let n = name.as_bytes();
    e[4..4 + n.len().min(32)].copy_from_slice(&n[..n.len().min(32)]);
    let what = b"added by pcresample";
    e[160..160 + what.len()].copy_from_slice(what);
    e
}

/// Descriptors for `columns`, after `gap` undocumented bytes (described as one type-0 run).
pub(crate) fn entries(columns: &[Column], mut gap: usize) -> Vec<u8> {
    let mut out = Vec::new();
    while gap > 0 {
        let run = gap.min(255);
        out.extend_from_slice(&entry("", 0, u8::try_from(run).unwrap_or(255)));
        gap -= run;
    }
    for c in columns {
        out.extend_from_slice(&entry(&c.name, code_of(c.ty), 0));
    }
    out
}

/// A whole extra-bytes VLR (54-byte header, then `data`).
pub(crate) fn vlr(data: &[u8]) -> Vec<u8> {
    let mut v = vec![0u8; 54];
    v[2..11].copy_from_slice(b"LASF_Spec");
    v[18..20].copy_from_slice(&4u16.to_le_bytes());
    v[20..22].copy_from_slice(&u16::try_from(data.len()).unwrap_or(u16::MAX).to_le_bytes());
    let what = b"extra bytes";
    v[22..22 + what.len()].copy_from_slice(what);
    v.extend_from_slice(data);
    v
}
