//! LAS and LAZ out: [`write_selected`]. LAS to LAS copies the input's header, VLRs, chosen
//! records and EVLRs byte for byte from a memory map, patching only the counts, returns per
//! number, bounds and offsets, and appends added columns (score, weight, ...) as described
//! extra bytes. LAZ in or out goes through the `las` crate (records only). Either way the
//! header bounds are the quantised extremes of the written records, and a COPC input's info
//! VLR and hierarchy EVLR are dropped: a reordered subset is not a COPC octree.
//!
//! [`write_moved`] writes every point with new coordinates (`denoise`): each record's X, Y, Z
//! re-quantised to the input's scale and offset (widened only when a point leaves the range
//! they represent), every other field as stored.

use super::las::f64_at;
use super::las_copy::copy_records;
use super::{bad, las_extra, map, staging, unwind, Column, Format};
use crate::error::Result;
use std::collections::HashMap;
use std::path::Path;

/// Writes the points `keep` of the LAS/LAZ file `input` (in that order) to `output`, LAZ
/// when `compress`, with the input's header (version, point format, scale, offset, VLRs
/// such as the CRS; counts and bounds recomputed), via a temporary file and a rename.
///
/// The `extra` columns (one value per kept point, e.g. score, weight, index) are appended to
/// each record as described extra bytes (LAS and LAZ alike).
pub fn write_selected(input: &Path, output: &Path, keep: &[u32], compress: bool, extra: &[Column]) -> Result<()> {
    write_records(input, output, keep, compress, extra, None)
}

/// The scale and offset of a file written by [`write_moved`], per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantisation {
    /// Scale per axis (x, y, z).
    pub scale: [f64; 3],
    /// Offset per axis.
    pub offset: [f64; 3],
    /// True when the input's scale and offset could not represent a moved point, so the
    /// offset (and, if the span needs it, the scale) changed; a warning says so.
    pub widened: bool,
}

impl Quantisation {
    /// The record integer of coordinate `v` on axis `a` (rounded, as the `las` crate does).
    pub(super) fn integer(&self, v: f64, a: usize) -> f64 {
        ((v - self.offset[a]) / self.scale[a]).round()
    }

    fn fits(&self, v: f64, a: usize) -> bool {
        (f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&self.integer(v, a))
    }
}

/// Writes every point of the LAS/LAZ file `input` with the coordinates `xyz` (one per point,
/// in file order) to `output`, LAZ when `compress`: X, Y, Z re-quantised to the input's scale
/// and offset, every other field of each record as stored, header bounds from the written
/// records. When a point falls outside what the input's scale and offset can represent
/// (32-bit integers), the offset moves by whole scale steps to the middle of the points
/// (coarsening the scale tenfold at a time only if their span needs it), with a warning.
pub fn write_moved(
    input: &Path,
    output: &Path,
    xyz: &[[f64; 3]],
    compress: bool,
    extra: &[Column],
) -> Result<Quantisation> {
    let q = {
        let d = map(input)?;
        if d.len() < 227 || &d[..4] != b"LASF" {
            return Err(bad(input, "not a LAS/LAZ file (no `LASF` magic at offset 0)"));
        }
        let scale = [f64_at(&d, 131), f64_at(&d, 139), f64_at(&d, 147)];
        let offset = [f64_at(&d, 155), f64_at(&d, 163), f64_at(&d, 171)];
        quantisation(output, xyz, scale, offset)?
    };
    let n = u32::try_from(xyz.len()).map_err(|_| bad(output, "more than 2^32 points"))?;
    let keep: Vec<u32> = (0..n).collect();
    write_records(input, output, &keep, compress, extra, Some((xyz, &q)))?;
    Ok(q)
}

/// The input's scale and offset if every point fits, else the widened ones (see
/// [`write_moved`]).
pub(super) fn quantisation(output: &Path, xyz: &[[f64; 3]], scale: [f64; 3], offset: [f64; 3]) -> Result<Quantisation> {
    let mut q = Quantisation {
        scale,
        offset,
        widened: false,
    };
    for a in 0..3 {
        let (lo, hi) = xyz.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p[a]), h.max(p[a]))
        });
        if xyz.is_empty() || (q.fits(lo, a) && q.fits(hi, a)) {
            continue;
        }
        let axis = ["x", "y", "z"][a];
        if !(lo.is_finite() && hi.is_finite() && scale[a] > 0.0) {
            return Err(bad(
                output,
                format!("{axis} from {lo} to {hi} cannot be stored with scale {}", scale[a]),
            ));
        }
        // A span of at most 4e9 steps, centred, stays within i32 (±2.147e9).
        let mut s = scale[a];
        while (hi - lo) / s > 4.0e9 {
            s *= 10.0;
        }
        let o = offset[a] + ((0.5 * (lo + hi) - offset[a]) / s).round() * s;
        log::warn!(
            "{}: the points reach {axis} {lo}..{hi}, beyond what scale {} and offset {} store in 32 bits; \
             written with scale {s} and offset {o}",
            output.display(),
            scale[a],
            offset[a]
        );
        q.scale[a] = s;
        q.offset[a] = o;
        q.widened = true;
        if !(q.fits(lo, a) && q.fits(hi, a)) {
            return Err(bad(
                output,
                format!("{axis} from {lo} to {hi} cannot be stored in 32 bits"),
            ));
        }
    }
    Ok(q)
}

/// Moved coordinates and the scale and offset they are stored with.
pub(super) type Moved<'a> = Option<(&'a [[f64; 3]], &'a Quantisation)>;

pub(super) fn is_copc(user: &str, id: u16) -> bool {
    user == "copc" && (id == 1 || id == 1000)
}

/// Writes the points `keep` of `input` to `output`: by copying records when neither side is
/// LAZ ([`copy_records`]), else through the `las` crate.
fn write_records(
    input: &Path,
    output: &Path,
    keep: &[u32],
    compress: bool,
    extra: &[Column],
    moved: Moved<'_>,
) -> Result<()> {
    {
        let d = map(input)?;
        if !compress && d.len() >= 227 && &d[..4] == b"LASF" && d[104] & 0xc0 == 0 && Format::of(input)? == Format::Las
        {
            return copy_records(input, &d, output, keep, extra, moved);
        }
    }
    let mut reader = las::Reader::from_path(input).map_err(|e| bad(input, e))?;
    if let Some((xyz, _)) = moved {
        let n = reader.header().number_of_points();
        if n != xyz.len() as u64 {
            return Err(bad(output, format!("{} coordinates for {n} points", xyz.len())));
        }
    }
    let header = output_header(output, reader.header(), compress, extra, moved)?;
    let records = chosen_points(input, &mut reader, keep, extra, moved)?;
    // LAS before 1.4 counts returns 1 to 5 only; a file holding later returns is written as
    // 1.4 (the records are unchanged), or the writer's check refuses it.
    let mut header = header;
    if records.chosen.iter().flatten().any(|p| p.return_number > 5) && header.version() < las::Version::new(1, 4) {
        let mut b = las::Builder::from(header);
        b.version = las::Version::new(1, 4);
        header = b.into_header().map_err(|e| bad(output, e))?;
    }
    let staged = staging::Staged::new(output);
    write_staged(input, output, staged.path(), header, &records)?;
    staged.commit(output).map_err(|e| bad(output, e))
}

/// The header written through the `las` crate: the input's, LAZ when `compress`, its
/// LASzip and COPC records dropped, the moved points' scale and offset, `extra` described.
fn output_header(
    output: &Path,
    input: &las::Header,
    compress: bool,
    extra: &[Column],
    moved: Moved<'_>,
) -> Result<las::Header> {
    let mut builder = las::Builder::from(input.clone());
    builder.point_format.is_compressed = compress;
    // The LASzip VLR describes the input's compression; the writer adds its own. A subset in
    // another order is no COPC octree: its info VLR and hierarchy EVLR go.
    builder
        .vlrs
        .retain(|v| !(is_copc(&v.user_id, v.record_id) || v.user_id == "laszip encoded" && v.record_id == 22204));
    builder.evlrs.retain(|v| !is_copc(&v.user_id, v.record_id));
    if let Some((_, q)) = moved {
        builder.transforms = las::Vector {
            x: las::Transform {
                scale: q.scale[0],
                offset: q.offset[0],
            },
            y: las::Transform {
                scale: q.scale[1],
                offset: q.offset[1],
            },
            z: las::Transform {
                scale: q.scale[2],
                offset: q.offset[2],
            },
        };
    }
    if !extra.is_empty() {
        describe_extra(output, &mut builder, extra)?;
    }
    builder.into_header().map_err(|e| bad(output, e))
}

/// Widens the records by the `extra` columns and describes them in the extra-bytes VLR
/// (extended, or added).
fn describe_extra(output: &Path, builder: &mut las::Builder, extra: &[Column]) -> Result<()> {
    let had = usize::from(builder.point_format.extra_bytes);
    let added: usize = extra.iter().map(|c| c.ty.size()).sum();
    builder.point_format.extra_bytes =
        u16::try_from(had + added).map_err(|_| bad(output, format!("records cannot take {added} more bytes")))?;
    match builder
        .vlrs
        .iter_mut()
        .find(|v| v.user_id == "LASF_Spec" && v.record_id == 4)
    {
        Some(v) => {
            let gap = had.saturating_sub(las_extra::described_len(&v.data));
            las_extra::rename_clashes(&mut v.data, extra);
            v.data.extend_from_slice(&las_extra::entries(extra, gap));
        }
        None => builder.vlrs.push(las::Vlr {
            user_id: "LASF_Spec".into(),
            record_id: 4,
            description: "extra bytes".into(),
            data: las_extra::entries(extra, had),
        }),
    }
    Ok(())
}

/// The chosen points, gathered in one pass over the input, and where each of `keep` is
/// among them (the first place of a point kept twice).
fn chosen_points<'a>(
    input: &Path,
    reader: &mut las::Reader,
    keep: &'a [u32],
    extra: &'a [Column],
    moved: Moved<'a>,
) -> Result<Chosen<'a>> {
    let mut slot = HashMap::with_capacity(keep.len());
    for (k, &i) in keep.iter().enumerate() {
        slot.entry(i).or_insert(k);
    }
    let mut chosen: Vec<Option<las::Point>> = vec![None; keep.len()];
    let reached = std::cell::Cell::new(0);
    unwind::guarded(input, &reached, || {
        for (i, p) in reader.points().enumerate() {
            reached.set(i as u64);
            let p = p.map_err(|e| bad(input, format!("point {i}: {e}")))?;
            if let Some(&k) = u32::try_from(i).ok().and_then(|i| slot.get(&i)) {
                chosen[k] = Some(p);
            }
        }
        Ok(())
    })?;
    Ok(Chosen {
        keep,
        slot,
        chosen,
        extra,
        moved,
    })
}

/// The points to write through the `las` crate, and what goes into each.
struct Chosen<'a> {
    keep: &'a [u32],
    /// Where each kept point is in `chosen`.
    slot: HashMap<u32, usize>,
    chosen: Vec<Option<las::Point>>,
    extra: &'a [Column],
    moved: Moved<'a>,
}

/// Writes the chosen points in `keep` order to the staged file `tmp` with `header`, then
/// patches its bounds to the written record integers' extremes.
fn write_staged(input: &Path, output: &Path, tmp: &Path, header: las::Header, r: &Chosen<'_>) -> Result<()> {
    let extended = header.point_format().is_extended;
    let t = header.transforms();
    let q = Quantisation {
        scale: [t.x.scale, t.y.scale, t.z.scale],
        offset: [t.x.offset, t.y.offset, t.z.offset],
        widened: false,
    };
    // The record integers' extremes, for the header's bounds (the crate rounds its bounds
    // outwards, a scale step past the points).
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let file = std::fs::File::create(tmp).map_err(|e| bad(tmp, e))?;
    let mut w = las::Writer::new(std::io::BufWriter::new(file), header).map_err(|e| bad(output, e))?;
    let mut written = Ok(());
    for (k, &i) in r.keep.iter().enumerate() {
        let p = r.chosen[r.slot[&i]].clone();
        written = match p {
            Some(mut p) => {
                if let Some((xyz, _)) = r.moved {
                    [p.x, p.y, p.z] = xyz[i as usize];
                }
                if extended {
                    p.scan_angle = exact_scan_angle(p.scan_angle);
                }
                for (a, v) in [p.x, p.y, p.z].into_iter().enumerate() {
                    let step = q.integer(v, a);
                    lo[a] = lo[a].min(step);
                    hi[a] = hi[a].max(step);
                }
                for c in r.extra {
                    p.extra_bytes.extend_from_slice(c.bytes(k));
                }
                w.write_point(p).map_err(|e| bad(output, e))
            }
            None => Err(bad(input, format!("point {i} is past the end of the file"))),
        };
        if written.is_err() {
            break;
        }
    }
    if written.is_ok() {
        written = w.close().map_err(|e| bad(output, e));
    }
    if written.is_err() {
        // The writer's Drop would try to finish the file again (and the laz encoder
        // can panic on a half-written stream): drop it without finishing.
        std::mem::forget(w);
        return written;
    }
    drop(w);
    if !r.keep.is_empty() {
        patch_bounds(tmp, &q, lo, hi).map_err(|e| bad(tmp, e))?;
    }
    Ok(())
}

/// The crate stores a format 6–10 scan angle (its f32 degrees) as `(degrees / 0.006) as
/// i16`, truncating: a read angle of n steps often comes back as n - 1. This gives the f32
/// whose truncation is n: half a step further from zero.
fn exact_scan_angle(degrees: f32) -> f32 {
    let n = (degrees / 0.006_f32).round();
    if n == 0.0 {
        0.0
    } else {
        (n + 0.5_f32.copysign(n)) * 0.006_f32
    }
}

/// Writes the bounds of record integers `lo`..`hi` (stored as `scale * i + offset`, as the
/// readers compute coordinates) into the header of the written file `path`.
fn patch_bounds(path: &Path, q: &Quantisation, lo: [f64; 3], hi: [f64; 3]) -> std::io::Result<()> {
    use std::io::{Seek, Write};
    let mut b = [0u8; 48];
    for a in 0..3 {
        let v = |i: f64| q.scale[a] * i + q.offset[a];
        b[16 * a..16 * a + 8].copy_from_slice(&v(hi[a]).to_le_bytes());
        b[16 * a + 8..16 * a + 16].copy_from_slice(&v(lo[a]).to_le_bytes());
    }
    let mut f = std::fs::OpenOptions::new().write(true).open(path)?;
    f.seek(std::io::SeekFrom::Start(179))?;
    f.write_all(&b)?;
    f.sync_all()
}
