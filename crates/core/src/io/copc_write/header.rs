//! The LAS 1.4 header, the VLR and EVLR headers and the COPC info VLR of a COPC file.

#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    reason = "LAS fields are clamped to their ranges before the casts; counts are below 2^32"
)]

use super::{Cube, Quantisation};

fn text(field: &mut [u8], s: &str) {
    let b = s.as_bytes();
    let n = b.len().min(field.len());
    field[..n].copy_from_slice(&b[..n]);
}

pub(super) fn vlr_bytes(user: &str, id: u16, what: &str, data: &[u8]) -> Vec<u8> {
    let mut v = vec![0u8; 54];
    text(&mut v[2..18], user);
    v[18..20].copy_from_slice(&id.to_le_bytes());
    v[20..22].copy_from_slice(&(data.len() as u16).to_le_bytes());
    text(&mut v[22..54], what);
    v.extend_from_slice(data);
    v
}

pub(super) fn evlr_header(user: &str, id: u16, what: &str, len: u64) -> Vec<u8> {
    let mut v = vec![0u8; 60];
    text(&mut v[2..18], user);
    v[18..20].copy_from_slice(&id.to_le_bytes());
    v[20..28].copy_from_slice(&len.to_le_bytes());
    text(&mut v[28..60], what);
    v
}

/// The 160 bytes of the `copc` info VLR: the cube, the root's spacing from its `root`
/// points, the hierarchy's root page, the GPS time range.
pub(super) fn info(c: Cube, root: usize, gps: (f64, f64), (root_at, root_len): (u64, u64)) -> Vec<u8> {
    let mut v = Vec::with_capacity(160);
    #[allow(clippy::cast_precision_loss, reason = "a spacing")]
    let spacing = 2.0 * c.halfsize / (root as f64).sqrt();
    for f in [c.centre[0], c.centre[1], c.centre[2], c.halfsize, spacing] {
        v.extend_from_slice(&f.to_le_bytes());
    }
    v.extend_from_slice(&root_at.to_le_bytes());
    v.extend_from_slice(&root_len.to_le_bytes());
    for f in [gps.0, gps.1] {
        v.extend_from_slice(&f.to_le_bytes());
    }
    v.resize(160, 0);
    v
}

/// The LAS 1.4 header (375 bytes): `bounds` the lowest and highest stored integers (none
/// for an empty file), `by_return` the points per return number.
pub(super) fn header(
    q: &Quantisation,
    bounds: Option<([i32; 3], [i32; 3])>,
    by_return: &[u64; 15],
    (format, record): (u8, usize),
    (points_at, vlr_count): (u64, u32),
    (evlr_at, points): (u64, usize),
) -> Vec<u8> {
    let mut h = vec![0u8; 375];
    h[..4].copy_from_slice(b"LASF");
    h[6..8].copy_from_slice(&16u16.to_le_bytes()); // WKT
    h[24] = 1;
    h[25] = 4;
    text(&mut h[26..58], "pcresample");
    text(&mut h[58..90], concat!("pcresample lod ", env!("CARGO_PKG_VERSION")));
    let (day, year) = today();
    h[90..92].copy_from_slice(&day.to_le_bytes());
    h[92..94].copy_from_slice(&year.to_le_bytes());
    h[94..96].copy_from_slice(&375u16.to_le_bytes());
    h[96..100].copy_from_slice(&(points_at as u32).to_le_bytes());
    h[100..104].copy_from_slice(&vlr_count.to_le_bytes());
    h[104] = format | 0x80;
    h[105..107].copy_from_slice(&(record as u16).to_le_bytes());
    for a in 0..3 {
        h[131 + 8 * a..139 + 8 * a].copy_from_slice(&q.scale[a].to_le_bytes());
        h[155 + 8 * a..163 + 8 * a].copy_from_slice(&q.offset[a].to_le_bytes());
        let world = |v: i32| q.offset[a] + q.scale[a] * f64::from(v);
        let (lo, hi) = bounds.map_or((0.0, 0.0), |(lo, hi)| (world(lo[a]), world(hi[a])));
        h[179 + 16 * a..187 + 16 * a].copy_from_slice(&hi.to_le_bytes());
        h[187 + 16 * a..195 + 16 * a].copy_from_slice(&lo.to_le_bytes());
    }
    h[235..243].copy_from_slice(&evlr_at.to_le_bytes());
    h[243..247].copy_from_slice(&1u32.to_le_bytes());
    h[247..255].copy_from_slice(&(points as u64).to_le_bytes());
    for (k, c) in by_return.iter().enumerate() {
        h[255 + 8 * k..263 + 8 * k].copy_from_slice(&c.to_le_bytes());
    }
    h
}

/// Today's day of the year (1-based) and year, from the system clock (UTC).
fn today() -> (u16, u16) {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut days = secs / 86_400;
    let mut year = 1970u64;
    loop {
        let leap = (year.is_multiple_of(4) && !year.is_multiple_of(100)) || year.is_multiple_of(400);
        let len = if leap { 366 } else { 365 };
        if days < len {
            return ((days + 1) as u16, year as u16);
        }
        days -= len;
        year += 1;
    }
}
