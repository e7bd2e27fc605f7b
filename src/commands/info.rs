//! `info`: count, box, attributes and spacing of a point file, read as a stream.

use crate::args::IoArgs;
use crate::files::{read_options, with_progress};
use anyhow::{Context, Result};
use pcresample::graph::cpu;
use pcresample::io::{self, Format};
use pcresample::{GraphConfig, GraphKind, PointCloud, Sigma};
use serde_json::{json, Value};
use std::path::Path;
use std::time::Instant;

/// Points `info` keeps for the spacing: every point of a file this size or smaller, a
/// regular subsample (every 2nd, 4th, ... point) of a larger one, so memory stays bounded.
const INFO_SAMPLE: usize = 1 << 21;

/// Reads a file for `info` batch by batch (`io::scan::summarize`: nothing per point kept
/// but the spacing sample), with the progress bar of [`read_table`].
fn summarize_input(input: &Path, io: &IoArgs, show: bool) -> Result<io::scan::Summary> {
    let options = read_options(io);
    let summary = with_progress(&options, show, || io::scan::summarize(input, &options, INFO_SAMPLE))?;
    anyhow::ensure!(
        summary.points > 0,
        "{}: the file holds no point{}",
        input.display(),
        if summary.skipped > 0 {
            format!(" with finite coordinates ({} skipped)", summary.skipped)
        } else {
            String::new()
        }
    );
    Ok(summary)
}

/// `info`: count, box, attributes and spacing, read as a stream (bounded memory); for
/// LAS/LAZ also the header (version, point format, scale, offset, CRS, VLRs, point fields).
pub(crate) fn info_file(input: &Path, iox: &IoArgs, json_out: bool, quiet: bool) -> Result<()> {
    let t = Instant::now();
    let summary = summarize_input(input, iox, crate::progress::enabled(quiet))?;
    let cloud = PointCloud::from_f64(&summary.sample).with_context(|| input.display().to_string())?;
    let t_read = t.elapsed().as_secs_f64();
    let (lo, hi) = (summary.min, summary.max);
    // Spacing: the median nearest-neighbour distance of every point (kNN k = 1, CPU path),
    // of the sample's points in a file over INFO_SAMPLE points.
    let g = cpu::build_graph(
        &cloud,
        &GraphConfig {
            kind: GraphKind::knn(1),
            sigma: Sigma::Auto,
        },
    )?;
    let mut d: Vec<f32> = g.dist2.iter().map(|v| v.sqrt()).collect();
    d.sort_by(f32::total_cmp);
    let median = d.get(d.len() / 2).copied().unwrap_or(0.0);
    let duplicates = d.iter().filter(|&&v| v == 0.0).count();
    let attrs: Vec<Value> = summary
        .columns
        .iter()
        .map(|(name, ty)| json!({ "name": name, "type": ty.ply_name() }))
        .collect();
    let las = match Format::of(input) {
        Ok(Format::Las | Format::Laz) => Some(io::las::info(input)?),
        _ => None,
    };
    let mut v = json!({
        "input": input.display().to_string(), "points": summary.points, "skipped_non_finite": summary.skipped,
        "min": lo, "max": hi, "attributes": attrs, "rgb": summary.rgb,
        "median_spacing": median, "mean_spacing": g.sigma, "points_with_a_duplicate": duplicates,
        "spacing_points": summary.sample.len(), "spacing_every": summary.sample_every,
        "bounds": iox.bounds.map(|b| [b.min, b.max]), "max_depth": iox.max_depth,
        "seconds_read": t_read,
    });
    if let Some(h) = &las {
        v["las"] = json!({
            "version": format!("{}.{}", h.version.0, h.version.1), "point_format": h.point_format,
            "compressed": h.compressed, "record_length": h.record_length, "points": h.points,
            "scale": h.scale, "offset": h.offset, "crs": h.crs,
            "vlrs": h.vlrs.iter().map(|r| json!({ "user_id": r.user_id, "record_id": r.record_id,
                "description": r.description, "length": r.length, "extended": r.extended })).collect::<Vec<_>>(),
            "fields": h.fields.iter().map(|(n, t)| json!({ "name": n, "type": t.ply_name() })).collect::<Vec<_>>(),
        });
    }
    if json_out {
        println!("{v}");
    } else {
        let names: Vec<String> = summary
            .columns
            .iter()
            .map(|(name, ty)| format!("{name} ({ty})"))
            .collect();
        println!(
            "{}: {} points{}; x {:.3}..{:.3}, y {:.3}..{:.3}, z {:.3}..{:.3}; attributes: {}; nearest-neighbour spacing median {}, mean {}; {} points have an exact duplicate; read in {:.2} s",
            input.display(),
            summary.points,
            if summary.skipped > 0 { format!(" ({} non-finite skipped)", summary.skipped) } else { String::new() },
            lo[0],
            hi[0],
            lo[1],
            hi[1],
            lo[2],
            hi[2],
            if names.is_empty() { "none".to_owned() } else { names.join(", ") },
            significant(f64::from(median)),
            significant(f64::from(g.sigma)),
            duplicates,
            t_read
        );
        if summary.sample_every > 1 {
            println!(
                "  (spacing and duplicates of every {}th point: {} of the {} points; memory stays bounded)",
                summary.sample_every,
                summary.sample.len(),
                summary.points
            );
        }
        if let Some(h) = &las {
            let g = |v: [f64; 3]| v.map(|x| x.to_string()).join(" ");
            let records: Vec<String> = h
                .vlrs
                .iter()
                .map(|r| {
                    let kind = if r.extended { "EVLR " } else { "" };
                    format!(
                        "{kind}{}/{} \"{}\" ({} B)",
                        r.user_id, r.record_id, r.description, r.length
                    )
                })
                .collect();
            let fields: Vec<String> = h.fields.iter().map(|(n, t)| format!("{n} ({t})")).collect();
            println!(
                "{}LAS {}.{}, point format {} ({}-byte records, {} points declared); scale {}, offset {}; CRS: {}; records: {}; point fields: x, y, z, {}",
                if h.compressed { "LAZ: " } else { "" },
                h.version.0,
                h.version.1,
                h.point_format,
                h.record_length,
                h.points,
                g(h.scale),
                g(h.offset),
                h.crs.as_deref().unwrap_or("none"),
                if records.is_empty() { "none".to_owned() } else { records.join(", ") },
                fields.join(", ")
            );
        }
    }
    Ok(())
}

/// `v` to 4 significant digits: plain from 0.001 to 99999, else in exponent notation
/// (`1.234e-5`); 0 as `0`.
fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { "0".to_owned() } else { v.to_string() };
    }
    #[allow(clippy::cast_possible_truncation, reason = "a decimal exponent of a finite f64")]
    let e = v.abs().log10().floor() as i32;
    if (-3..5).contains(&e) {
        format!("{v:.*}", usize::try_from(3 - e).unwrap_or(0))
    } else {
        format!("{v:.3e}")
    }
}
