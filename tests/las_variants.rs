//! Every LAS/LAZ variant as a small fixture in `tests/fixtures/las/`, each read here and
//! compared with what laspy + lazrs (an independent reader; `scripts/las_fixtures.py`)
//! recorded in `expected.json`.
//!
//! The fixtures are written by [`write_fixtures`] (`UPDATE_FIXTURES=1`): uncompressed LAS
//! 1.0–1.4, point formats 0–10, with extra bytes, waveform packets and an EVLR, by the `las`
//! crate; LAZ by the `laz` crate's compressor behind a header built here, in each layout a
//! reader meets: fixed-size chunks with the table at the header's offset, variable-size
//! chunks, the table's offset -1 with the real one in the last 8 bytes (a streaming
//! writer), no table at all, and LASzip 1.0's pointwise stream (compressor 1, version-1
//! items), which no crate writes: it is one chunk compressed with version-1 items, with its
//! 8-byte table offset and its table cut out and the VLR's compressor set to 1, the layout
//! of LAStools' `test.laz`.

use std::io::{Cursor, Seek, Write};
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/las")
}

const N: usize = 100;

/// An uncompressed LAS written by the `las` crate.
fn las_file(version: (u8, u8), format: u8, extra: u16, evlr: bool) -> Vec<u8> {
    let mut b = las::Builder::from(version);
    b.point_format = las::point::Format::new(format).expect("format");
    b.point_format.extra_bytes = extra;
    b.transforms = las::Vector {
        x: las::Transform {
            scale: 0.01,
            offset: 1000.0,
        },
        y: las::Transform {
            scale: 0.01,
            offset: 2000.0,
        },
        z: las::Transform {
            scale: 0.001,
            offset: 0.0,
        },
    };
    if extra > 0 {
        // One u16 field called `extra_u16`, then unnamed bytes (LAS 1.4 extra-bytes VLR).
        let mut desc = vec![0u8; 192];
        desc[2] = 3;
        desc[4..13].copy_from_slice(b"extra_u16");
        b.vlrs.push(las::Vlr {
            user_id: "LASF_Spec".into(),
            record_id: 4,
            description: "extra bytes".into(),
            data: desc,
        });
    }
    if evlr {
        b.evlrs.push(las::Vlr {
            user_id: "pcresample".into(),
            record_id: 7,
            description: "an EVLR after the points".into(),
            data: (0..100u8).collect(),
        });
    }
    let header = b.into_header().expect("header");
    let fmt = *header.point_format();
    let mut w = las::Writer::new(Cursor::new(Vec::new()), header).expect("writer");
    for i in 0..N {
        let f = i as f64;
        let mut p = las::Point {
            x: 1000.0 + (f * 37.0 % 1000.0) * 0.01,
            y: 2000.0 + (f * f % 777.0) * 0.01,
            z: (f * 0.123).sin() * 50.0,
            intensity: (i * 613 % 65_536) as u16,
            return_number: (i % 3 + 1) as u8,
            number_of_returns: 3,
            classification: las::point::Classification::new((i % 10) as u8).unwrap_or_default(),
            scan_angle: (i % 60) as f32 - 30.0,
            user_data: (i % 256) as u8,
            point_source_id: (i * 7) as u16,
            ..Default::default()
        };
        if fmt.has_gps_time {
            p.gps_time = Some(100_000.0 + f * 0.25);
        }
        if fmt.has_color {
            p.color = Some(las::Color::new((i * 600) as u16, (i * 300) as u16, 65_535 - i as u16));
        }
        if fmt.has_nir {
            p.nir = Some((i * 11) as u16);
        }
        if fmt.has_waveform {
            p.waveform = Some(las::raw::point::Waveform {
                wave_packet_descriptor_index: 1,
                byte_offset_to_waveform_data: 60 + i as u64 * 64,
                waveform_packet_size_in_bytes: 64,
                return_point_waveform_location: 1.5,
                ..Default::default()
            });
        }
        if extra > 0 {
            p.extra_bytes = (0..extra).map(|k| (i as u16 * 3 + k) as u8).collect();
        }
        w.write_point(p).expect("point");
    }
    w.into_inner().expect("close").into_inner()
}

fn u16_at(d: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([d[o], d[o + 1]])
}
fn u32_at(d: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(d[o..o + 4].try_into().expect("4"))
}
fn u64_at(d: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(d[o..o + 8].try_into().expect("8"))
}

/// How the points of a LAZ fixture are laid out.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Layout {
    /// Chunks of this many points, table at the header's offset.
    Fixed(u32),
    /// Chunks of 10, 40, 7, ... points (variable-size), table at the header's offset.
    Variable,
    /// Variable-size chunks of these sizes (a COPC file's nodes).
    Sizes(&'static [usize]),
    /// Fixed chunks; -1 at the point data, the table's offset in the last 8 bytes.
    TableAtEnd,
    /// Fixed chunks; -1 at the point data and no table.
    NoTable,
    /// LASzip 1.0: compressor 1, version-1 items, one stream, no table offset.
    Pointwise,
    /// Compressor 2 with version-1 items (LASzip 1.x chunked).
    ChunkedV1,
}

/// Compresses an uncompressed LAS into LAZ with `layout`.
fn laz_file(las_bytes: &[u8], layout: Layout) -> Vec<u8> {
    let d = las_bytes;
    let (header_size, offset, nvlr) = (usize::from(u16_at(d, 94)), u32_at(d, 96) as usize, u32_at(d, 100));
    let format = d[104];
    let record = usize::from(u16_at(d, 105));
    let count = u32_at(d, 107).max(if d[25] >= 4 { u64_at(d, 247) as u32 } else { 0 }) as usize;
    let base = las::point::Format::new(format).expect("format").len() as usize;
    let extra = (record - base) as u16;
    let items = if matches!(layout, Layout::Pointwise | Layout::ChunkedV1) {
        use laz::las::{Point0, Point1, Point2, Point3};
        use laz::LazItemRecordBuilder as B;
        match format {
            0 => B::version_1_of::<Point0>(extra),
            1 => B::version_1_of::<Point1>(extra),
            2 => B::version_1_of::<Point2>(extra),
            _ => B::version_1_of::<Point3>(extra),
        }
    } else {
        laz::LazItemRecordBuilder::default_for_point_format_id(format, extra).expect("items")
    };
    let vlr = match layout {
        Layout::Variable | Layout::Sizes(_) => laz::LazVlrBuilder::new(items).with_variable_chunk_size().build(),
        Layout::Pointwise => laz::LazVlrBuilder::new(items).with_fixed_chunk_size(50_000).build(),
        _ => laz::LazVlrBuilder::new(items).with_fixed_chunk_size(32).build(),
    };
    let mut vlr_data = Vec::new();
    vlr.write_to(&mut vlr_data).expect("vlr");
    if layout == Layout::Pointwise {
        vlr_data[..2].copy_from_slice(&1u16.to_le_bytes());
    }
    // The header and VLRs, the laszip VLR added after the last one (padding kept after it).
    let mut vlr_end = header_size;
    for _ in 0..nvlr {
        vlr_end += 54 + usize::from(u16_at(d, vlr_end + 20));
    }
    let mut out = Vec::new();
    out.extend_from_slice(&d[..vlr_end]);
    out.extend_from_slice(&0u16.to_le_bytes());
    let mut user = [0u8; 16];
    user[..14].copy_from_slice(b"laszip encoded");
    out.extend_from_slice(&user);
    out.extend_from_slice(&22204u16.to_le_bytes());
    out.extend_from_slice(&(vlr_data.len() as u16).to_le_bytes());
    out.extend_from_slice(&[0u8; 32]);
    out.extend_from_slice(&vlr_data);
    out.extend_from_slice(&d[vlr_end..offset]);
    let new_offset = out.len();
    out[96..100].copy_from_slice(&(new_offset as u32).to_le_bytes());
    out[100..104].copy_from_slice(&(nvlr + 1).to_le_bytes());
    out[104] = format | 0x80;
    let records = &d[offset..offset + count * record];
    let mut cur = Cursor::new(out);
    cur.seek(std::io::SeekFrom::End(0)).expect("seek");
    {
        let mut c = laz::LasZipCompressor::new(&mut cur, vlr.clone()).expect("compressor");
        if let Layout::Variable | Layout::Sizes(_) = layout {
            let sizes: &[usize] = match layout {
                Layout::Sizes(s) => s,
                _ => &[10, 40, 7, 43],
            };
            let mut at = 0;
            for len in sizes.iter().copied().cycle() {
                let len = len.min(count - at);
                c.compress_many(&records[at * record..(at + len) * record])
                    .expect("compress");
                at += len;
                if at == count {
                    break;
                }
                c.finish_current_chunk().expect("chunk");
            }
        } else {
            c.compress_many(records).expect("compress");
        }
        c.done().expect("done");
    }
    let mut out = cur.into_inner();
    let table_at = u64_at(&out, new_offset) as usize;
    match layout {
        Layout::TableAtEnd => {
            out[new_offset..new_offset + 8].copy_from_slice(&(-1i64).to_le_bytes());
            out.extend_from_slice(&(table_at as u64).to_le_bytes());
        }
        Layout::NoTable => {
            out.truncate(table_at);
            out[new_offset..new_offset + 8].copy_from_slice(&(-1i64).to_le_bytes());
        }
        Layout::Pointwise => {
            out.truncate(table_at);
            out.drain(new_offset..new_offset + 8);
        }
        _ => {}
    }
    // EVLRs after the points: copied, and LAS 1.4's EVLR offset moved.
    if d[25] >= 4 && u32_at(d, 243) > 0 {
        let evlr_at = u64_at(d, 235) as usize;
        let moved = out.len() as u64;
        out[235..243].copy_from_slice(&moved.to_le_bytes());
        out.extend_from_slice(&d[evlr_at..]);
    }
    out
}

/// One fixture: name, LAS version, point format, extra bytes, EVLR, LAZ layout.
type Variant = (String, (u8, u8), u8, u16, bool, Option<Layout>);

/// The fixtures.
fn variants() -> Vec<Variant> {
    let mut v = Vec::new();
    let versions = [
        (1, 0),
        (1, 1),
        (1, 2),
        (1, 2),
        (1, 3),
        (1, 3),
        (1, 4),
        (1, 4),
        (1, 4),
        (1, 4),
        (1, 4),
    ];
    for (format, &ver) in versions.iter().enumerate() {
        let format = format as u8;
        let stem = format!("v1{}_f{format}", ver.1);
        v.push((format!("{stem}.las"), ver, format, 0, false, None));
        v.push((format!("{stem}.laz"), ver, format, 0, false, Some(Layout::Fixed(32))));
    }
    for (stem, ver, format) in [("v12_f1", (1, 2), 1), ("v14_f7", (1, 4), 7)] {
        v.push((
            format!("{stem}_variable.laz"),
            ver,
            format,
            0,
            false,
            Some(Layout::Variable),
        ));
        v.push((
            format!("{stem}_table_at_end.laz"),
            ver,
            format,
            0,
            false,
            Some(Layout::TableAtEnd),
        ));
        v.push((
            format!("{stem}_no_table.laz"),
            ver,
            format,
            0,
            false,
            Some(Layout::NoTable),
        ));
        v.push((format!("{stem}_extra.las"), ver, format, 5, false, None));
        v.push((
            format!("{stem}_extra.laz"),
            ver,
            format,
            5,
            false,
            Some(Layout::Fixed(32)),
        ));
    }
    v.push(("v14_f6_evlr.las".into(), (1, 4), 6, 0, true, None));
    v.push(("v14_f6_evlr.laz".into(), (1, 4), 6, 0, true, Some(Layout::Fixed(32))));
    v.push((
        "v13_f5_extra_variable.laz".into(),
        (1, 3),
        5,
        3,
        false,
        Some(Layout::Variable),
    ));
    for (stem, ver, format) in [("v10_f0", (1, 0), 0), ("v12_f1", (1, 2), 1), ("v12_f3", (1, 2), 3)] {
        v.push((
            format!("{stem}_pointwise.laz"),
            ver,
            format,
            0,
            false,
            Some(Layout::Pointwise),
        ));
        v.push((
            format!("{stem}_chunked_v1.laz"),
            ver,
            format,
            0,
            false,
            Some(Layout::ChunkedV1),
        ));
    }
    v.push((
        "v12_f1_pointwise_extra.laz".into(),
        (1, 2),
        1,
        2,
        false,
        Some(Layout::Pointwise),
    ));
    v
}

/// The COPC fixture's octree (root cube: centre 8, 8, 8, half size 8): its nodes in file
/// order, with their point counts (10 at the root, 40 on level 1, 150 on level 2).
const COPC_NODES: &[(i32, [i32; 3])] = &[
    (0, [0, 0, 0]),
    (1, [0, 0, 0]),
    (1, [1, 0, 0]),
    (1, [0, 1, 1]),
    (1, [1, 1, 1]),
    (2, [0, 0, 0]),
    (2, [3, 0, 0]),
    (2, [1, 2, 3]),
    (2, [3, 3, 3]),
    (2, [2, 1, 0]),
];
const COPC_SIZES: &[usize] = &[10, 10, 10, 10, 10, 30, 30, 30, 30, 30];

/// A small COPC 1.0 file: LAS 1.4 format 7 (las crate), one chunk per octree node (the
/// `laz` compressor, variable-size chunks), the COPC info VLR first and a hierarchy EVLR of
/// the nodes (written here from the COPC 1.0 layout). Each node's points lie in its cube.
fn copc_file() -> Vec<u8> {
    let mut b = las::Builder::from((1, 4));
    b.point_format = las::point::Format::new(7).expect("format");
    b.transforms = las::Vector {
        x: las::Transform {
            scale: 0.001,
            offset: 0.0,
        },
        y: las::Transform {
            scale: 0.001,
            offset: 0.0,
        },
        z: las::Transform {
            scale: 0.001,
            offset: 0.0,
        },
    };
    b.vlrs.push(las::Vlr {
        user_id: "copc".into(),
        record_id: 1,
        description: "copc info".into(),
        data: vec![0; 160],
    });
    let header = b.into_header().expect("header");
    let mut w = las::Writer::new(Cursor::new(Vec::new()), header).expect("writer");
    let mut i = 0usize;
    for (&(level, key), &n) in COPC_NODES.iter().zip(COPC_SIZES) {
        let side = 16.0 / f64::from(1 << level);
        for k in 0..n {
            let u = |m: usize| ((i * m + k * 7) % 97) as f64 / 97.0 * 0.98 + 0.01;
            let p = las::Point {
                x: side * (f64::from(key[0]) + u(13)),
                y: side * (f64::from(key[1]) + u(29)),
                z: side * (f64::from(key[2]) + u(53)),
                intensity: (i * 100) as u16,
                return_number: 1,
                number_of_returns: 1,
                gps_time: Some(i as f64),
                color: Some(las::Color::new(i as u16, 2 * i as u16, 3 * i as u16)),
                ..Default::default()
            };
            w.write_point(p).expect("point");
            i += 1;
        }
    }
    let las_bytes = w.into_inner().expect("close").into_inner();
    let mut out = laz_file(&las_bytes, Layout::Sizes(COPC_SIZES));
    // The nodes' chunks, from the chunk table.
    let data = u32_at(&out, 96) as usize;
    let mut c = Cursor::new(&out[..]);
    c.set_position(data as u64);
    let vlr = laz::LazVlrBuilder::new(laz::LazItemRecordBuilder::default_for_point_format_id(7, 0).expect("items"))
        .with_variable_chunk_size()
        .build();
    let table = laz::laszip::ChunkTable::read_from(&mut c, &vlr).expect("table");
    let mut at = data as u64 + 8;
    let mut entries = Vec::new();
    for ((&(level, key), e), &n) in COPC_NODES.iter().zip(table.as_ref()).zip(COPC_SIZES) {
        assert_eq!(e.point_count as usize, n);
        for v in [level, key[0], key[1], key[2]] {
            entries.extend_from_slice(&v.to_le_bytes());
        }
        entries.extend_from_slice(&at.to_le_bytes());
        entries.extend_from_slice(&(e.byte_count as i32).to_le_bytes());
        entries.extend_from_slice(&(n as i32).to_le_bytes());
        at += e.byte_count;
    }
    // The hierarchy EVLR at the end, and the header and info VLR pointing at it.
    let evlr = out.len();
    out.extend_from_slice(&0u16.to_le_bytes());
    let mut user = [0u8; 16];
    user[..4].copy_from_slice(b"copc");
    out.extend_from_slice(&user);
    out.extend_from_slice(&1000u16.to_le_bytes());
    out.extend_from_slice(&(entries.len() as u64).to_le_bytes());
    out.extend_from_slice(&[0u8; 32]);
    out.extend_from_slice(&entries);
    out[235..243].copy_from_slice(&(evlr as u64).to_le_bytes());
    out[243..247].copy_from_slice(&1u32.to_le_bytes());
    assert_eq!(&out[377..381], b"copc", "the info VLR comes first");
    let info = 375 + 54;
    for (k, v) in [8.0f64, 8.0, 8.0, 8.0, 1.0].iter().enumerate() {
        out[info + 8 * k..info + 8 * k + 8].copy_from_slice(&v.to_le_bytes());
    }
    out[info + 40..info + 48].copy_from_slice(&(evlr as u64 + 60).to_le_bytes());
    out[info + 48..info + 56].copy_from_slice(&(entries.len() as u64).to_le_bytes());
    out[info + 64..info + 72].copy_from_slice(&(i as f64 - 1.0).to_le_bytes());
    out
}

/// Writes the fixtures (`UPDATE_FIXTURES=1`; then run `scripts/las_fixtures.py --write` to
/// record what laspy reads).
#[test]
fn write_fixtures() {
    if std::env::var("UPDATE_FIXTURES").as_deref() != Ok("1") {
        return;
    }
    std::fs::create_dir_all(dir()).expect("dir");
    for (name, ver, format, extra, evlr, layout) in variants() {
        let las = las_file(ver, format, extra, evlr);
        let bytes = match layout {
            None => las,
            Some(l) => laz_file(&las, l),
        };
        std::fs::File::create(dir().join(&name))
            .and_then(|mut f| f.write_all(&bytes))
            .expect("write");
    }
    std::fs::write(dir().join("octree.copc.laz"), copc_file()).expect("write");
}

/// Our reader's figures for a file, in `expected.json`'s terms.
fn figures(path: &Path) -> serde_json::Value {
    let t = pcresample::io::read(path, &Default::default()).unwrap_or_else(|e| panic!("{e}"));
    let d = std::fs::read(path).expect("read");
    let f64_at = |o: usize| f64::from_le_bytes(d[o..o + 8].try_into().expect("8"));
    let (scale, offset) = (
        [f64_at(131), f64_at(139), f64_at(147)],
        [f64_at(155), f64_at(163), f64_at(171)],
    );
    let ints: Vec<[i64; 3]> = t
        .xyz
        .iter()
        .map(|p| [0, 1, 2].map(|a| ((p[a] - offset[a]) / scale[a]).round() as i64))
        .collect();
    let weighted: i64 = ints
        .iter()
        .enumerate()
        .map(|(i, q)| (i as i64 + 1) * (q[0] + 2 * q[1] + 3 * q[2]))
        .sum();
    let sum = |name: &str| t.column(name).map(|c| (0..c.len()).map(|i| c.get(i)).sum::<f64>());
    let mut copc = serde_json::json!({});
    if path.to_string_lossy().ends_with(".copc.laz") {
        // As laspy's CopcReader queries them: the points down to levels 0, 1, 2, and in a box.
        let levels: Vec<usize> = (0..3)
            .map(|d| {
                let o = pcresample::io::ReadOptions {
                    max_depth: Some(d),
                    ..Default::default()
                };
                pcresample::io::read(path, &o).expect("depth").len()
            })
            .collect();
        let o = pcresample::io::ReadOptions {
            bounds: pcresample::io::Bounds::parse("12,12,12,16,16,16").ok(),
            ..Default::default()
        };
        copc = serde_json::json!({ "copc_levels": levels, "copc_box": pcresample::io::read(path, &o).expect("box").len() });
    }
    let mut v = serde_json::json!({
        "points": t.len(),
        "first": ints.first(),
        "last": ints.last(),
        "weighted": weighted,
        "intensity": sum("intensity"),
        "classification": sum("classification"),
        "return_number": sum("return_number"),
        "gps_time": sum("gps_time"),
        "red": sum("red"),
        "blue": sum("blue"),
        "extra_u16": sum("extra_u16"),
    });
    if let (Some(v), Some(c)) = (v.as_object_mut(), copc.as_object()) {
        v.extend(c.clone());
    }
    v
}

/// Every fixture reads as laspy read it: count, first and last point, an order-sensitive
/// checksum of the coordinates, and sums of the attributes.
#[test]
fn every_variant_reads_as_laspy_reads_it() {
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir().join("expected.json")).expect("expected.json"))
            .expect("json");
    let files = expected.as_object().expect("object");
    assert_eq!(
        files.len(),
        variants().len() + 1,
        "one entry per fixture (and the COPC one)"
    );
    for (name, want) in files {
        let got = figures(&dir().join(name));
        for (key, w) in want.as_object().expect("object") {
            let g = &got[key];
            let same = match (g.as_f64(), w.as_f64()) {
                (Some(a), Some(b)) => (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                _ => g == w,
            };
            assert!(same, "{name}: {key} is {g}, laspy read {w}");
        }
    }
}

/// The COPC fixture by depth and by box: the nodes' counts as its hierarchy was written.
#[test]
fn the_copc_fixture_reads_by_depth_and_box() {
    use pcresample::io::{read, Bounds, ReadOptions};
    let path = dir().join("octree.copc.laz");
    let whole = read(&path, &ReadOptions::default()).expect("whole");
    assert_eq!(whole.len(), 200);
    for (depth, want) in [(0, 10), (1, 50), (2, 200), (9, 200)] {
        let t = read(
            &path,
            &ReadOptions {
                max_depth: Some(depth),
                ..Default::default()
            },
        )
        .expect("depth");
        assert_eq!(t.len(), want, "depth {depth}");
    }
    // The cube of node 2-(3,3,3) (12..16 on every axis): its 30 points and those of the
    // root's and of node 1-(1,1,1)'s that fall in it; only those 3 nodes are decoded.
    let b = Bounds::parse("12,12,12,16,16,16").expect("box");
    let options = ReadOptions {
        bounds: Some(b),
        ..Default::default()
    };
    let t = read(&path, &options).expect("box");
    let want = whole.xyz.iter().filter(|p| b.contains(p)).count();
    assert_eq!(t.len(), want);
    assert!(t.len() >= 30);
    let nodes = pcresample::io::scan::copc_nodes(&path, &options).expect("nodes");
    let keys: Vec<(i32, [i32; 3])> = nodes.iter().map(|n| (n.level, n.xyz)).collect();
    assert_eq!(keys, [(0, [0, 0, 0]), (1, [1, 1, 1]), (2, [3, 3, 3])]);
    assert_eq!(nodes.iter().map(|n| n.points).sum::<u32>(), 50);
}
