//! Readers and writers against issue #17: COPC inputs written as plain LAS/LAZ, exact LAZ
//! header bounds, every LAS field as a column (and so a PLY property), `denoise` to LAS/LAZ,
//! text and PLY inputs with columns the readers cannot use, LAS metadata in `info`, and
//! text output in shortest exact form. The `las` crate is the independent reader.

use crate::common::shared_data;
use pcresample::io::{self, Column, Table};
use std::path::{Path, PathBuf};
use std::process::Command;

fn pcresample() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pcresample"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pcresample-writers-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("dir");
    d
}

fn read(path: &Path) -> Table {
    io::read(path, &Default::default()).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Runs the binary; stdout (parsed as JSON when `json`) and stderr.
fn run(args: &[&std::ffi::OsStr]) -> (String, String) {
    let o = pcresample().args(args).output().expect("run");
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    );
    assert!(o.status.success(), "{args:?}: {err}");
    (out, err)
}

fn os(s: &str) -> &std::ffi::OsStr {
    s.as_ref()
}

/// The columns of `a` at rows `rows` equal the columns of `b`, name for name, type for type.
fn same_columns(a: &Table, rows: &[u32], b: &Table, what: &str) {
    for c in &a.columns {
        let got = b
            .column(&c.name)
            .unwrap_or_else(|| panic!("{what}: no column {}", c.name));
        assert_eq!(got, &c.select(rows), "{what}: column {}", c.name);
    }
}

fn bounds_are_the_points(path: &Path) {
    let mut r = las::Reader::from_path(path).expect("las crate opens it");
    let b = r.header().bounds();
    let pts: Vec<las::Point> = r.points().map(|p| p.expect("point")).collect();
    let ext = |f: fn(&las::Point) -> f64| {
        pts.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v), h.max(v)))
    };
    for (axis, (lo, hi), (min, max)) in [
        ("x", ext(|p| p.x), (b.min.x, b.max.x)),
        ("y", ext(|p| p.y), (b.min.y, b.max.y)),
        ("z", ext(|p| p.z), (b.min.z, b.max.z)),
    ] {
        assert_eq!((min, max), (lo, hi), "{}: header {axis} bounds", path.display());
    }
}

/// Item 1: a COPC input resampled to LAS and LAZ gives plain files (no COPC info VLR or
/// hierarchy EVLR) that hold every written point, each field as in the input.
#[test]
fn copc_in_plain_las_and_laz_out() {
    let dir = scratch("copc");
    let input = shared_data("1.2-with-color.copc.laz");
    let original = read(&input);
    for name in ["kept.las", "kept.laz"] {
        let out = dir.join(name);
        run(&[
            os("-q"),
            os("resample"),
            input.as_os_str(),
            os("-o"),
            out.as_os_str(),
            os("--ratio=0.5"),
            os("--device=cpu"),
        ]);
        let r = las::Reader::from_path(&out).expect("las crate opens it");
        let h = r.header();
        assert!(
            h.all_vlrs().all(|v| v.user_id != "copc"),
            "{name}: COPC records left: {:?}",
            h.all_vlrs().map(|v| (&v.user_id, v.record_id)).collect::<Vec<_>>()
        );
        assert!(
            h.vlrs().iter().any(|v| v.record_id == 2112),
            "{name}: the CRS WKT is kept"
        );
        let kept = read(&out);
        assert_eq!(h.number_of_points(), kept.len() as u64);
        assert_eq!(kept.len(), original.len().div_ceil(2));
        let rows: Vec<u32> = (0..kept.len())
            .map(|k| kept.column("index").expect("index").get(k) as u32)
            .collect();
        for (k, &i) in rows.iter().enumerate() {
            assert_eq!(kept.xyz[k], original.xyz[i as usize], "{name} row {k}");
        }
        same_columns(&original, &rows, &kept, name);
        bounds_are_the_points(&out);
    }
}

/// Item 1, LAS to LAS (records copied from the memory map): a COPC info VLR and hierarchy
/// EVLR are dropped, other VLRs and EVLRs kept with their data, offsets right.
#[test]
fn copc_records_dropped_when_copying_las() {
    let dir = scratch("copc-copy");
    let input = dir.join("copc-like.las");
    let mut b = las::Builder::from((1, 4));
    b.point_format = las::point::Format::new(6).expect("format");
    let vlr = |user: &str, id: u16, data: &[u8]| las::Vlr {
        user_id: user.into(),
        record_id: id,
        description: format!("{user} {id}"),
        data: data.to_vec(),
    };
    b.vlrs.push(vlr("copc", 1, &[7; 160]));
    b.vlrs.push(vlr("mine", 3, b"a vlr kept"));
    b.evlrs.push(vlr("copc", 1000, &[9; 64]));
    b.evlrs.push(vlr("mine", 4, b"an evlr kept"));
    let mut w = las::Writer::from_path(&input, b.into_header().expect("header")).expect("writer");
    for i in 0..50 {
        w.write_point(las::Point {
            x: f64::from(i),
            y: f64::from(i * 2),
            z: f64::from(i % 7),
            intensity: i as u16,
            return_number: 1,
            number_of_returns: 1,
            gps_time: Some(f64::from(i) * 0.5),
            ..Default::default()
        })
        .expect("point");
    }
    w.close().expect("close");
    let keep: Vec<u32> = (0..50).rev().step_by(3).collect();
    let out = dir.join("out.las");
    io::las::write_selected(&input, &out, &keep, false, &[]).expect("write");
    let mut r = las::Reader::from_path(&out).expect("las crate opens it");
    let h = r.header().clone();
    let ids = |v: &[las::Vlr]| v.iter().map(|v| (v.user_id.clone(), v.record_id)).collect::<Vec<_>>();
    assert_eq!(ids(h.vlrs()), [("mine".to_owned(), 3)]);
    assert_eq!(ids(h.evlrs()), [("mine".to_owned(), 4)]);
    assert_eq!(h.vlrs()[0].data, b"a vlr kept");
    assert_eq!(h.evlrs()[0].data, b"an evlr kept");
    let pts: Vec<las::Point> = r.points().map(|p| p.expect("point")).collect();
    assert_eq!(pts.len(), keep.len());
    for (p, &i) in pts.iter().zip(&keep) {
        assert_eq!((p.x, p.intensity), (f64::from(i), i as u16));
    }
    same_columns(&read(&input), &keep, &read(&out), "copied");
}

/// Item 4: LAZ (through the `las` crate) and LAS outputs carry header bounds equal to the
/// extremes of their records, not a scale step outside.
#[test]
fn laz_and_las_header_bounds_are_the_points() {
    let dir = scratch("bounds");
    let input = shared_data("autzen_trim.las");
    for name in ["kept.laz", "kept.las"] {
        let out = dir.join(name);
        run(&[
            os("-q"),
            os("resample"),
            input.as_os_str(),
            os("-o"),
            out.as_os_str(),
            os("--ratio=0.1"),
            os("--device=cpu"),
        ]);
        bounds_are_the_points(&out);
    }
    // A subset whose z extremes are values the crate's outward rounding moves: one whose
    // (z - offset) / scale lies just above a whole number (the max), one just below (the min).
    let t = read(&input);
    let tr = las::Reader::from_path(&input).expect("las").header().transforms().z;
    let steps = |z: f64| (z - tr.offset) / tr.scale;
    let zs: Vec<f64> = t.xyz.iter().map(|p| p[2]).collect();
    let hi = zs
        .iter()
        .copied()
        .filter(|&z| steps(z).ceil() != steps(z).round())
        .fold(f64::MIN, f64::max);
    let lo = zs
        .iter()
        .copied()
        .filter(|&z| steps(z).floor() != steps(z).round() && z < hi)
        .fold(f64::MAX, f64::min);
    assert!(lo < hi, "autzen has such values ({lo}, {hi})");
    let keep: Vec<u32> = (0..t.len() as u32)
        .filter(|&i| (lo..=hi).contains(&zs[i as usize]))
        .collect();
    for name in ["edges.laz", "edges.las"] {
        let out = dir.join(name);
        io::las::write_selected(&input, &out, &keep, name.ends_with(".laz"), &[]).expect("write");
        bounds_are_the_points(&out);
    }
}

/// Item 5: every LAS field is a column, the own LAS reader and the `las`-crate LAZ path give
/// the same columns (LAS to LAZ, LAZ to LAS, COPC to LAS), and their values are what the
/// `las` crate decodes.
#[test]
fn every_las_field_is_a_column_on_both_paths() {
    let dir = scratch("fields");
    let autzen = shared_data("autzen_trim.las");
    let a = read(&autzen);
    let names: Vec<&str> = a.columns.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "intensity",
            "return_number",
            "number_of_returns",
            "classification",
            "scan_direction",
            "edge_of_flight_line",
            "synthetic",
            "key_point",
            "withheld",
            "scan_angle_rank",
            "user_data",
            "point_source_id",
            "red",
            "green",
            "blue",
            "gps_time"
        ]
    );
    let mut reader = las::Reader::from_path(&autzen).expect("las");
    let col = |name: &str| a.column(name).unwrap_or_else(|| panic!("{name}"));
    for (i, p) in reader.points().enumerate() {
        let p = p.expect("point");
        let want = [
            ("scan_angle_rank", f64::from(p.scan_angle)),
            ("user_data", f64::from(p.user_data)),
            ("point_source_id", f64::from(p.point_source_id)),
            ("synthetic", f64::from(u8::from(p.is_synthetic))),
            ("key_point", f64::from(u8::from(p.is_key_point))),
            ("withheld", f64::from(u8::from(p.is_withheld))),
            ("edge_of_flight_line", f64::from(u8::from(p.is_edge_of_flight_line))),
            (
                "scan_direction",
                f64::from(u8::from(p.scan_direction == las::point::ScanDirection::LeftToRight)),
            ),
        ];
        for (name, v) in want {
            assert_eq!(col(name).get(i), v, "{name} of point {i}");
        }
    }
    assert!(col("scan_angle_rank").to_f32().iter().any(|&v| v != 0.0));
    assert!(col("point_source_id").to_f32().iter().any(|&v| v != 0.0));
    // The same points through the other path, each way.
    let cases = [
        (autzen.clone(), "autzen.laz"),
        (shared_data("zurich.laz"), "zurich.las"),
        (shared_data("1.2-with-color.copc.laz"), "copc.las"),
    ];
    for (input, name) in cases {
        let t = read(&input);
        let all: Vec<u32> = (0..t.len() as u32).collect();
        let out = dir.join(name);
        io::las::write_selected(&input, &out, &all, name.ends_with(".laz"), &[]).expect("write");
        let back = read(&out);
        assert_eq!(back.xyz, t.xyz, "{name}");
        let (x, y): (Vec<_>, Vec<_>) = (
            t.columns.iter().map(|c| (&c.name, c.ty)).collect(),
            back.columns.iter().map(|c| (&c.name, c.ty)).collect(),
        );
        assert_eq!(x, y, "{name}: same columns");
        same_columns(&t, &all, &back, name);
    }
    // Formats 6-10: overlap, scanner channel and the 16-bit scan angle.
    let copc = read(&shared_data("1.2-with-color.copc.laz"));
    for name in ["overlap", "scanner_channel", "scan_angle"] {
        assert!(copc.column(name).is_some(), "format 7 has {name}");
    }
    assert!(copc.column("scan_angle_rank").is_none());
}

/// Item 5 through the command line: a PLY from a LAS names every LAS field as a property.
#[test]
fn ply_from_las_carries_every_field() {
    let dir = scratch("ply-fields");
    let input = shared_data("autzen_trim.las");
    let out = dir.join("a.ply");
    run(&[
        os("-q"),
        os("resample"),
        input.as_os_str(),
        os("-o"),
        out.as_os_str(),
        os("--ratio=0.05"),
        os("--device=cpu"),
    ]);
    let bytes = std::fs::read(&out).expect("ply");
    let end = bytes.windows(10).position(|w| w == b"end_header").expect("header");
    let header = String::from_utf8_lossy(&bytes[..end]);
    for prop in [
        "char scan_angle_rank",
        "uchar user_data",
        "ushort point_source_id",
        "uchar synthetic",
        "uchar key_point",
        "uchar withheld",
        "uchar scan_direction",
        "uchar edge_of_flight_line",
    ] {
        assert!(header.contains(&format!("property {prop}\n")), "{prop} in\n{header}");
    }
    let (original, kept) = (read(&input), read(&out));
    let rows: Vec<u32> = (0..kept.len())
        .map(|k| kept.column("index").expect("index").get(k) as u32)
        .collect();
    same_columns(&original, &rows, &kept, "a.ply");
}

/// Item 6: `denoise` writes LAS and LAZ: the denoised coordinates (as in its PLY output)
/// within half a scale step, every other field as in the input, bounds from the records.
#[test]
fn denoise_writes_las_and_laz() {
    let dir = scratch("denoise");
    let input = shared_data("autzen_trim.las");
    let original = read(&input);
    let ply = dir.join("smooth.ply");
    run(&[
        os("-q"),
        os("denoise"),
        os("--device=cpu"),
        os("-o"),
        ply.as_os_str(),
        input.as_os_str(),
    ]);
    let smooth = read(&ply);
    for name in ["smooth.las", "smooth.laz"] {
        let out = dir.join(name);
        let (json, _) = run(&[
            os("-q"),
            os("denoise"),
            os("--device=cpu"),
            os("--json"),
            os("-o"),
            out.as_os_str(),
            input.as_os_str(),
        ]);
        let v: serde_json::Value = serde_json::from_str(&json).expect("JSON");
        assert_eq!(v["quantisation"]["widened"], false, "{v}");
        let back = read(&out);
        assert_eq!(back.len(), original.len());
        let moved = (0..back.len()).filter(|&i| back.xyz[i] != original.xyz[i]).count();
        assert!(moved > back.len() / 2, "{name}: points moved ({moved})");
        for i in 0..back.len() {
            for a in 0..3 {
                let d = (back.xyz[i][a] - smooth.xyz[i][a]).abs();
                assert!(
                    d <= 0.005 + 1e-9,
                    "{name} point {i} axis {a}: {d} from the denoised point"
                );
            }
        }
        let all: Vec<u32> = (0..original.len() as u32).collect();
        same_columns(&original, &all, &back, name);
        bounds_are_the_points(&out);
        let h = las::Reader::from_path(&out).expect("las").header().clone();
        assert_eq!(h.transforms().x.scale, 0.01);
    }
}

/// Item 6, the widening path: points at the very edge of what 32-bit integers hold (at
/// scale 1) move past it in the f32 pipeline; the output gets a wider scale, with a
/// warning, and keeps every other field.
#[test]
fn denoise_widens_the_scale_when_points_leave_its_range() {
    let dir = scratch("widen");
    let input = dir.join("edge.las");
    let mut b = las::Builder::from((1, 2));
    b.point_format = las::point::Format::new(0).expect("format");
    b.transforms = las::Vector {
        x: las::Transform {
            scale: 1.0,
            offset: 0.0,
        },
        y: las::Transform {
            scale: 1.0,
            offset: 0.0,
        },
        z: las::Transform {
            scale: 1.0,
            offset: 0.0,
        },
    };
    let mut w = las::Writer::from_path(&input, b.into_header().expect("header")).expect("writer");
    for side in [1.0, -1.0] {
        for j in 0..40 {
            w.write_point(las::Point {
                x: side * (f64::from(i32::MAX) - f64::from(j)),
                y: f64::from(j % 8),
                z: f64::from(j / 8),
                intensity: j as u16 + 7,
                user_data: j as u8,
                point_source_id: 300 + j as u16,
                return_number: 1,
                number_of_returns: 1,
                ..Default::default()
            })
            .expect("point");
        }
    }
    w.close().expect("close");
    let out = dir.join("out.las");
    let o = pcresample()
        .args(["denoise", "--device=cpu", "--json", "-o"])
        .arg(&out)
        .arg(&input)
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("beyond what scale 1 and offset 0"), "a warning: {err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["quantisation"]["widened"], true, "{v}");
    let scale = v["quantisation"]["scale"][0].as_f64().expect("scale");
    assert!(scale > 1.0, "{v}");
    let h = las::Reader::from_path(&out)
        .expect("las crate opens it")
        .header()
        .clone();
    assert_eq!(h.transforms().x.scale, scale);
    let (original, back) = (read(&input), read(&out));
    let all: Vec<u32> = (0..original.len() as u32).collect();
    same_columns(&original, &all, &back, "widened");
    let ply = dir.join("out.ply");
    run(&[
        os("-q"),
        os("denoise"),
        os("--device=cpu"),
        os("-o"),
        ply.as_os_str(),
        input.as_os_str(),
    ]);
    let smooth = read(&ply);
    assert!(
        smooth.xyz.iter().any(|p| p[0] > f64::from(i32::MAX)),
        "the test moves a point past i32"
    );
    for (p, q) in back.xyz.iter().zip(&smooth.xyz) {
        for a in 0..3 {
            assert!((p[a] - q[a]).abs() <= 0.5 * scale, "{p:?} vs the denoised {q:?}");
        }
    }
    bounds_are_the_points(&out);
}

/// Item 7: a text column is skipped with a warning naming it; the numeric columns stay.
#[test]
fn text_columns_are_skipped_by_name() {
    let dir = scratch("text");
    let csv = dir.join("t.csv");
    std::fs::write(&csv, "x,y,z,c\n1,2,3,a\n2,3,4,b\n").expect("write");
    let o = pcresample().args(["info", "--json"]).arg(&csv).output().expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("non-numeric") && err.contains("c (`a`)"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["points"], 2);
    assert_eq!(v["attributes"], serde_json::json!([]));
    let mixed = dir.join("m.txt");
    std::fs::write(
        &mixed,
        "# x label y z intensity\n1 tree 2 3 10\n4 road 5 6 20.5\n7 tree 8 9 30\n",
    )
    .expect("write");
    let t = read(&mixed);
    assert_eq!(t.xyz, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]]);
    assert_eq!(t.columns.len(), 1);
    assert_eq!(t.column("intensity").expect("intensity").to_f32(), [10.0, 20.5, 30.0]);
}

/// Item 7: a PLY vertex element with a list property reads (ascii, both binary byte
/// orders), the list skipped with a warning naming it.
#[test]
fn ply_vertex_lists_are_skipped() {
    let dir = scratch("ply-list");
    let head = |format: &str| {
        format!(
            "ply\nformat {format} 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
             property list uchar int neighbours\nproperty float z\nproperty uchar label\nend_header\n"
        )
    };
    let rows: [([f32; 3], &[i32], u8); 3] = [
        ([1.0, 2.0, 3.0], &[4, 5], 9),
        ([4.0, 5.0, 6.0], &[], 8),
        ([7.5, 8.0, 9.0], &[1, 2, 3], 7),
    ];
    let mut ascii = head("ascii");
    let mut little = head("binary_little_endian").into_bytes();
    let mut big = head("binary_big_endian").into_bytes();
    for (p, list, label) in rows {
        let ints: Vec<String> = list.iter().map(i32::to_string).collect();
        ascii.push_str(&format!(
            "{} {} {} {} {} {label}\n",
            p[0],
            p[1],
            list.len(),
            ints.join(" "),
            p[2]
        ));
        for (out, be) in [(&mut little, false), (&mut big, true)] {
            let f = |v: f32| if be { v.to_be_bytes() } else { v.to_le_bytes() };
            out.extend_from_slice(&f(p[0]));
            out.extend_from_slice(&f(p[1]));
            out.push(list.len() as u8);
            for v in list {
                out.extend_from_slice(&if be { v.to_be_bytes() } else { v.to_le_bytes() });
            }
            out.extend_from_slice(&f(p[2]));
            out.push(label);
        }
    }
    for (name, bytes) in [("a.ply", ascii.into_bytes()), ("l.ply", little), ("b.ply", big)] {
        let path = dir.join(name);
        std::fs::write(&path, bytes).expect("write");
        let t = read(&path);
        assert_eq!(t.xyz, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.5, 8.0, 9.0]], "{name}");
        assert_eq!(t.columns.len(), 1, "{name}");
        assert_eq!(t.column("label").expect("label").data, [9, 8, 7], "{name}");
        let o = pcresample().args(["info"]).arg(&path).output().expect("run");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{name}: {err}");
        assert!(err.contains("neighbours"), "{name}: the warning names the list: {err}");
    }
    // A list that runs past the data is an error, not a panic.
    let path = dir.join("short.ply");
    let mut bytes = head("binary_little_endian").into_bytes();
    bytes.extend_from_slice(&[0; 8]);
    bytes.push(200);
    std::fs::write(&path, bytes).expect("write");
    let e = io::read(&path, &Default::default()).expect_err("truncated").to_string();
    assert!(e.contains("truncated"), "{e}");
}

/// Item 8: `info` prints a LAS header's version, format, scale, offset, CRS, records and
/// point fields (text and JSON); spacing with significant digits, 0 as `0`.
#[test]
fn info_describes_las_headers_and_spacing() {
    let autzen = shared_data("autzen_trim.las");
    let (json, _) = run(&[os("info"), os("--json"), autzen.as_os_str()]);
    let v: serde_json::Value = serde_json::from_str(&json).expect("JSON");
    let las = &v["las"];
    assert_eq!(las["version"], "1.2", "{v}");
    assert_eq!(las["point_format"], 3);
    assert_eq!(las["record_length"], 34);
    assert_eq!(las["scale"], serde_json::json!([0.01, 0.01, 0.01]));
    assert_eq!(las["offset"], serde_json::json!([0.0, 0.0, 0.0]));
    let crs = las["crs"].as_str().expect("crs");
    assert!(
        crs.contains("NAD_1983_HARN_Lambert_Conformal_Conic") && crs.contains("foot"),
        "{crs}"
    );
    let fields: Vec<&str> = las["fields"]
        .as_array()
        .expect("fields")
        .iter()
        .map(|f| f["name"].as_str().expect("name"))
        .collect();
    assert!(
        fields.contains(&"scan_angle_rank") && fields.contains(&"gps_time"),
        "{fields:?}"
    );
    assert!(las["vlrs"]
        .as_array()
        .expect("vlrs")
        .iter()
        .any(|r| r["record_id"] == 34735));
    let (text, _) = run(&[os("info"), autzen.as_os_str()]);
    assert!(text.contains("LAS 1.2, point format 3 (34-byte records"), "{text}");
    assert!(text.contains("scale 0.01 0.01 0.01, offset 0 0 0"), "{text}");
    assert!(
        text.contains("CRS: WKT NAD_1983_HARN_Lambert_Conformal_Conic"),
        "{text}"
    );
    assert!(
        text.contains("GeoTIFF user-defined projected CRS \"NAD_1983_HARN_Lambert_Conformal_Conic"),
        "{text}"
    );
    let (json, _) = run(&[
        os("info"),
        os("--json"),
        shared_data("1.2-with-color.copc.laz").as_os_str(),
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).expect("JSON");
    let las = &v["las"];
    assert_eq!(
        (las["version"].as_str(), las["compressed"].as_bool()),
        (Some("1.4"), Some(true))
    );
    assert_eq!(las["point_format"], 7);
    assert!(las["crs"].as_str().expect("crs").starts_with("WKT "), "{v}");
    assert!(las["vlrs"]
        .as_array()
        .expect("vlrs")
        .iter()
        .any(|r| r["user_id"] == "copc" && r["extended"] == true));
    // Spacing: four significant digits, not four decimals.
    let bunny = shared_data("bun_zipper_res2.ply");
    let (text, _) = run(&[os("info"), bunny.as_os_str()]);
    let median = text
        .split("spacing median ")
        .nth(1)
        .and_then(|s| s.split(',').next())
        .expect("median");
    let digits = median.split('e').next().unwrap_or("").replace(['.', '-'], "");
    assert_eq!(digits.trim_start_matches('0').len(), 4, "{median} in {text}");
    let (text, _) = run(&[os("info"), shared_data("room_scan1.pcd").as_os_str()]);
    assert!(text.contains("spacing median 0,") || !text.contains("0.0000"), "{text}");
}

/// Item 13: text output prints each float in its shortest exact form.
#[test]
fn text_output_is_shortest_and_exact() {
    let dir = scratch("shortest");
    let mut c = Column::with_capacity("tiny", io::ScalarType::F64, 2);
    for v in [7.397476e-10_f64, 0.25] {
        c.data.extend_from_slice(&v.to_le_bytes());
    }
    let table = Table {
        xyz: vec![[1e-12, 636_001.76, 1e21], [0.5, -2.5e-7, 100.0]],
        columns: vec![c],
        format: io::Format::Text,
        skipped: 0,
    };
    let out = dir.join("t.xyz");
    io::text::write(&out, &table, &[0, 1], &[], ' ').expect("write");
    let text = std::fs::read_to_string(&out).expect("read");
    assert_eq!(
        text,
        "x y z tiny\n1e-12 636001.76 1e21 7.397476e-10\n0.5 -2.5e-7 100 0.25\n"
    );
    let back = read(&out);
    assert_eq!(back.xyz, table.xyz);
    assert_eq!(back.column("tiny").expect("tiny"), &table.columns[0]);
}
