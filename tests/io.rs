//! Every scan in ../shared/data loads with the count of valid points its README gives.

use crate::common::shared_data;

#[test]
fn every_shared_scan_loads() {
    if crate::common::no_shared_data() {
        return;
    }
    let expected = [
        ("bun_zipper.ply", 35_947),
        ("bun_zipper_res2.ply", 8_171),
        ("bun_zipper_res3.ply", 1_889),
        ("bun_zipper_res4.ply", 453),
        ("bun000.ply", 40_256),
        ("happyStandRight_0.ply", 78_056),
        ("igea.ply", 134_345),
        ("bunny.pcd", 397),
        ("table_scene_mug_stereo_textured.pcd", 209_280),
        ("milk_cartoon_all_small_clorox.pcd", 241_407),
        ("milk_color.pcd", 13_704),
        ("region_growing_rgb_tutorial.pcd", 259_847),
        ("room_scan1.pcd", 112_586),
        ("autzen_trim.las", 110_000),
        ("zurich.laz", 656_837),
        ("test.laz", 11_781),
        ("1.2-with-color.copc.laz", 1_065),
    ];
    for (name, count) in expected {
        let path = shared_data(name);
        let pts = pcresample::io::read_points(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(pts.len(), count, "{name}: valid points");
        assert!(pts.iter().all(|p| p.iter().all(|c| c.is_finite())), "{name}: finite");
    }
    // Spot checks against the README's bounding boxes. test.laz is LASzip 1.0's pointwise
    // layout (compressor 1, no chunk table): every point, in the README's box.
    let old = pcresample::io::read_points(&shared_data("test.laz")).expect("test.laz");
    let (lo, hi) = old.iter().fold(([f64::MAX; 3], [f64::MIN; 3]), |(lo, hi), p| {
        ([0, 1, 2].map(|a| lo[a].min(p[a])), [0, 1, 2].map(|a| hi[a].max(p[a])))
    });
    for (got, want) in lo
        .iter()
        .chain(&hi)
        .zip([2483569.14, 366203.87, 1480.88, 2484009.38, 366616.60, 1581.78])
    {
        assert!((got - want).abs() < 1e-6, "test.laz box {lo:?}..{hi:?}");
    }
    let igea = pcresample::io::read_points(&shared_data("igea.ply")).expect("igea");
    let max_x = igea.iter().map(|p| p[0]).fold(f64::MIN, f64::max);
    assert!((max_x - 0.03456).abs() < 1e-5, "igea x max {max_x}");
    let room = pcresample::io::read_points(&shared_data("room_scan1.pcd")).expect("room");
    let min_x = room.iter().map(|p| p[0]).fold(f64::MAX, f64::min);
    assert!((min_x + 13.7998).abs() < 1e-3, "room_scan1 x min {min_x}");
}

#[test]
fn broken_files_name_the_file_and_the_problem() {
    let dir = std::env::temp_dir().join(format!("pcresample-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let cases: [(&str, &[u8], &str); 4] = [
        ("magic.ply", b"plx\nformat ascii 1.0\nend_header\n", "no `ply` magic"),
        ("short.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x00\x00", "truncated"),
        ("lying.pcd", b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 5\nDATA ascii\n1 2 3\n", "ends after 1 of 5"),
        ("packed.pcd", b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 2\nDATA binary_compressed\n\x08\x00\x00\x00\x18\x00\x00\x00\x01\x02", "truncated"),
    ];
    for (name, bytes, what) in cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).expect("write");
        let err = pcresample::io::read_points(&path).expect_err(name).to_string();
        assert!(err.contains(name) && err.contains(what), "{name}: {err}");
    }
}

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("pcresample-io-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("dir");
    d
}

fn read(path: &std::path::Path) -> pcresample::io::Table {
    pcresample::io::read(path, &Default::default()).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Files in `dir` (names), sorted.
fn listing(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn attributes_of_the_shared_scans() {
    if crate::common::no_shared_data() {
        return;
    }
    use pcresample::io::ScalarType;
    let autzen = read(&shared_data("autzen_trim.las"));
    for (name, ty) in [
        ("intensity", ScalarType::U16),
        ("return_number", ScalarType::U8),
        ("classification", ScalarType::U8),
        ("red", ScalarType::U16),
        ("gps_time", ScalarType::F64),
    ] {
        let c = autzen.column(name).unwrap_or_else(|| panic!("autzen {name}"));
        assert_eq!(c.ty, ty, "{name}");
        assert_eq!(c.len(), 110_000);
    }
    let classes: std::collections::BTreeSet<u8> = autzen
        .column("classification")
        .expect("class")
        .data
        .iter()
        .copied()
        .collect();
    assert_eq!(
        classes.into_iter().collect::<Vec<_>>(),
        vec![1, 2],
        "README: classes 1 and 2"
    );
    // 8-bit colour in 16-bit fields: channels in [0, 1], not all zero.
    let rgb = autzen.rgb().expect("rgb");
    assert!(rgb.iter().flatten().all(|&v| (0.0..=1.0).contains(&v)));
    assert!(rgb[0].iter().any(|&v| v > 0.2));
    // The memory-mapped LAS reader agrees with the las crate, point for point.
    let mut reader = las::Reader::from_path(shared_data("autzen_trim.las")).expect("las");
    for (i, p) in reader.points().enumerate().step_by(101) {
        let p = p.expect("point");
        assert_eq!(autzen.xyz[i], [p.x, p.y, p.z], "point {i}");
        assert_eq!(autzen.column("intensity").expect("i").get(i), f64::from(p.intensity));
        assert_eq!(
            autzen.column("return_number").expect("r").get(i),
            f64::from(p.return_number)
        );
        assert_eq!(
            autzen.column("classification").expect("c").get(i),
            f64::from(u8::from(p.classification))
        );
        assert_eq!(
            autzen.column("green").expect("g").get(i),
            f64::from(p.color.expect("colour").green)
        );
    }
    // PCD packed colour: rgb as F4 bits, rgba as U4; the NaN pixels' colours are dropped with them.
    let room = read(&shared_data("region_growing_rgb_tutorial.pcd"));
    assert_eq!(room.column("rgb").expect("rgb").ty, ScalarType::F32);
    assert_eq!(room.skipped, 47_353);
    assert_eq!(room.column("rgb").expect("rgb").len(), 259_847);
    let milk = read(&shared_data("milk_color.pcd"));
    let rgba = milk.column("rgba").expect("rgba");
    assert_eq!(rgba.ty, ScalarType::U32);
    assert!((0..milk.len()).all(|i| rgba.bits32(i) >> 24 == 255), "alpha 255");
    assert!(milk.rgb().is_some());
    // PLY scalar properties keep their type.
    let bunny = read(&shared_data("bun_zipper_res4.ply"));
    let names: Vec<&str> = bunny.columns.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["confidence", "intensity"]);
    assert_eq!(bunny.column("intensity").expect("i").ty, ScalarType::F32);
}

/// A PLY with every scalar type, written ascii and binary both ways, reads the same.
#[test]
fn ply_round_trips_ascii_and_binary_with_attributes() {
    let dir = scratch("ply");
    type Row = (f32, f32, f32, u8, u8, u8, i16, u32, f64, i8);
    let rows: [Row; 3] = [
        (1.5, -2.25, 3.0, 255, 0, 17, -300, 70_000, 0.125, -5),
        (0.0, 1e-3, -7.5, 1, 2, 3, 32_000, 0, -1e300, 127),
        (4.0, 5.0, 6.0, 9, 8, 7, 0, u32::MAX, 2.5, 0),
    ];
    let header = |fmt: &str| {
        format!(
            "ply\nformat {fmt} 1.0\ncomment stray\nobj_info x\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
             property uchar red\nproperty uchar green\nproperty uchar blue\nproperty short s\nproperty uint u\nproperty double d\n\
             property char c\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        )
    };
    let mut ascii = header("ascii");
    let mut little = header("binary_little_endian").into_bytes();
    let mut big = header("binary_big_endian").into_bytes();
    for r in rows {
        ascii.push_str(&format!(
            "{} {} {} {} {} {} {} {} {:e} {}\n",
            r.0, r.1, r.2, r.3, r.4, r.5, r.6, r.7, r.8, r.9
        ));
        macro_rules! both {
            ($($v:expr),*) => {$(little.extend_from_slice(&$v.to_le_bytes()); big.extend_from_slice(&$v.to_be_bytes());)*};
        }
        both!(r.0, r.1, r.2, r.3, r.4, r.5, r.6, r.7, r.8, r.9);
    }
    ascii.push_str("3 0 1 2\n");
    let files = [("a.ply", ascii.into_bytes()), ("l.ply", little), ("b.ply", big)];
    let mut tables = Vec::new();
    for (name, bytes) in &files {
        std::fs::write(dir.join(name), bytes).expect("write");
        tables.push(read(&dir.join(name)));
    }
    for t in &tables[1..] {
        assert_eq!(t.xyz, tables[0].xyz);
        assert_eq!(t.columns, tables[0].columns);
    }
    let t = &tables[0];
    assert_eq!(t.xyz[1], [0.0, f64::from(1e-3f32), -7.5]);
    assert_eq!(t.column("s").expect("s").get(0), -300.0);
    assert_eq!(t.column("u").expect("u").get(2), f64::from(u32::MAX));
    assert_eq!(t.column("d").expect("d").get(1), -1e300);
    assert_eq!(t.column("c").expect("c").get(0), -5.0);
    // The writer keeps every column byte for byte, adds its own, in the order asked.
    let keep = [2u32, 0];
    let mut extra = pcresample::io::Column::with_capacity("band", pcresample::io::ScalarType::U8, 2);
    extra.data.extend_from_slice(&[4, 9]);
    let out = dir.join("out.ply");
    pcresample::io::ply_write::write(&out, t, &keep, std::slice::from_ref(&extra)).expect("write");
    let back = read(&out);
    assert_eq!(back.xyz, vec![t.xyz[2], t.xyz[0]]);
    for c in &t.columns {
        assert_eq!(back.column(&c.name).expect("kept"), &c.select(&keep), "{}", c.name);
    }
    assert_eq!(back.column("band").expect("band").data, vec![4, 9]);
    assert_eq!(
        listing(&dir),
        ["a.ply", "b.ply", "l.ply", "out.ply"],
        "no temporary file left"
    );
}

#[test]
fn pcd_and_text_round_trips() {
    let dir = scratch("pcd");
    let ascii = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb intensity\nSIZE 4 4 4 4 2\nTYPE F F F F U\nCOUNT 1 1 1 1 1\n\
                 WIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n1 2 3 4.2108e+06 7\nnan nan nan 0 0\n-1 0.5 2 1.1e-38 65535\n";
    std::fs::write(dir.join("a.pcd"), ascii).expect("write");
    let a = read(&dir.join("a.pcd"));
    assert_eq!(a.len(), 2, "the NaN point is skipped");
    assert_eq!(a.skipped, 1);
    assert_eq!(a.column("intensity").expect("i").get(1), 65535.0);
    // The same as binary.
    let mut bin = b"VERSION 0.7\nFIELDS x y z rgb intensity\nSIZE 4 4 4 4 2\nTYPE F F F F U\nCOUNT 1 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n".to_vec();
    for i in 0..2 {
        for v in a.xyz[i] {
            bin.extend_from_slice(&(v as f32).to_le_bytes());
        }
        bin.extend_from_slice(a.column("rgb").expect("rgb").bytes(i));
        bin.extend_from_slice(a.column("intensity").expect("i").bytes(i));
    }
    std::fs::write(dir.join("b.pcd"), &bin).expect("write");
    let b = read(&dir.join("b.pcd"));
    assert_eq!((b.xyz.clone(), b.columns.clone()), (a.xyz.clone(), a.columns.clone()));
    // Text: CSV with a header, XYZ without (names given), XYZ written and read back exactly.
    std::fs::write(dir.join("p.csv"), "X,Y,Z,intensity\n1.5,2,3,10\n4,5e-3,6,11\n").expect("csv");
    let csv = read(&dir.join("p.csv"));
    assert_eq!(csv.xyz, vec![[1.5, 2.0, 3.0], [4.0, 5e-3, 6.0]]);
    assert_eq!(csv.column("intensity").expect("i").get(1), 11.0);
    std::fs::write(dir.join("p.xyz"), "# scan\n10 1 2 3\n11 4 5 6\n").expect("xyz");
    let named = pcresample::io::read(
        &dir.join("p.xyz"),
        &pcresample::io::ReadOptions {
            columns: Some(vec!["intensity".into(), "x".into(), "y".into(), "z".into()]),
            ..Default::default()
        },
    )
    .expect("xyz");
    assert_eq!(named.xyz, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    let plain = read(&dir.join("p.xyz"));
    assert_eq!(plain.xyz[0], [10.0, 1.0, 2.0], "no header: x y z first");
    assert_eq!(plain.column("c3").expect("c3").get(1), 6.0);
    pcresample::io::text::write(&dir.join("out.xyz"), &a, &[1, 0], &[], ' ').expect("write");
    let back = read(&dir.join("out.xyz"));
    assert_eq!(back.xyz, vec![a.xyz[1], a.xyz[0]]);
    assert_eq!(back.column("intensity").expect("i").get(0), 65535.0);
    // The packed colour is also written as channels.
    assert!(back.column("red").is_some());
}

#[test]
fn las_and_laz_out_keep_header_and_records() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = scratch("las");
    let input = shared_data("autzen_trim.las");
    let table = read(&input);
    let keep: Vec<u32> = (0..110_000).step_by(37).rev().collect();
    for name in ["out.las", "out.laz"] {
        let out = dir.join(name);
        pcresample::io::las::write_selected(&input, &out, &keep, name.ends_with("laz"), &[]).expect("write");
        let back = read(&out);
        assert_eq!(back.len(), keep.len());
        for (k, &i) in keep.iter().enumerate() {
            assert_eq!(back.xyz[k], table.xyz[i as usize], "{name} point {k}");
        }
        for c in &table.columns {
            assert_eq!(
                back.column(&c.name).expect("column"),
                &c.select(&keep),
                "{name} {}",
                c.name
            );
        }
        let (a, b) = (
            las::Reader::from_path(&input).expect("in").header().clone(),
            las::Reader::from_path(&out).expect("out").header().clone(),
        );
        assert_eq!(a.transforms(), b.transforms(), "scale and offset kept");
        assert_eq!(a.point_format().to_u8().ok(), b.point_format().to_u8().ok());
        let crs = |h: &las::Header| h.vlrs().iter().filter(|v| v.user_id == "LASF_Projection").count();
        assert!(crs(&a) > 0 && crs(&a) == crs(&b), "CRS records kept");
        assert_eq!(b.number_of_points(), keep.len() as u64);
        let bounds = b.bounds();
        let min_x = keep.iter().map(|&i| table.xyz[i as usize][0]).fold(f64::MAX, f64::min);
        assert!((bounds.min.x - min_x).abs() < 1e-9, "bounds from the points");
    }
    // LAS to LAS copies the header's bytes (but counts and bounds) and each record as stored.
    let (src, out) = (
        std::fs::read(&input).expect("in"),
        std::fs::read(dir.join("out.las")).expect("out"),
    );
    let at = u32::from_le_bytes(src[96..100].try_into().expect("4")) as usize;
    let rl = usize::from(u16::from_le_bytes([src[105], src[106]]));
    assert_eq!(src[..107], out[..107], "header up to the counts");
    assert_eq!(src[227..at], out[227..at], "VLRs");
    for (k, &i) in keep.iter().enumerate() {
        let i = i as usize;
        assert_eq!(
            src[at + i * rl..at + (i + 1) * rl],
            out[at + k * rl..at + (k + 1) * rl],
            "record {k}"
        );
    }
    assert_eq!(out.len(), at + keep.len() * rl);
    // With added columns: described extra bytes after each record, read back as columns; the
    // las crate opens the file too.
    let mut score = pcresample::io::Column::with_capacity("score", pcresample::io::ScalarType::F32, keep.len());
    let mut index = pcresample::io::Column::with_capacity("index", pcresample::io::ScalarType::U32, keep.len());
    for &i in &keep {
        score.data.extend_from_slice(&(i as f32 * 0.5).to_le_bytes());
        index.data.extend_from_slice(&i.to_le_bytes());
    }
    let extra = [score, index];
    let out = dir.join("extra.las");
    pcresample::io::las::write_selected(&input, &out, &keep, false, &extra).expect("write");
    let back = read(&out);
    assert_eq!(back.column("score").expect("score"), &extra[0]);
    assert_eq!(back.column("index").expect("index"), &extra[1]);
    for c in &table.columns {
        assert_eq!(back.column(&c.name).expect("column"), &c.select(&keep), "{}", c.name);
    }
    let mut reader = las::Reader::from_path(&out).expect("the las crate opens it");
    assert_eq!(reader.header().number_of_points(), keep.len() as u64);
    let p = reader.points().next().expect("a point").expect("readable");
    assert_eq!(p.extra_bytes.len(), 8);
    assert_eq!(p.x, table.xyz[keep[0] as usize][0]);
    assert_eq!(listing(&dir), ["extra.las", "out.las", "out.laz"]);
}

/// Every kind of broken input gives an error naming the file, where, and what is wrong.
#[test]
fn bad_input_suite() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = scratch("bad");
    let las = std::fs::read(shared_data("autzen_trim.las")).expect("las");
    let laz = std::fs::read(shared_data("zurich.laz")).expect("laz");
    let chunk_at = u32::from_le_bytes(laz[96..100].try_into().expect("4")) as usize;
    let mut las_lying = las.clone();
    las_lying[107..111].copy_from_slice(&200_000u32.to_le_bytes());
    let mut laz_no_table = laz.clone();
    laz_no_table[chunk_at..chunk_at + 8].copy_from_slice(&(laz.len() as i64 + 99).to_le_bytes());
    let ply = |body: &str| {
        format!("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n{body}")
    };
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "truncated.las",
            las[..las.len() - 1000].to_vec(),
            "truncated: the header declares 110000 records",
        ),
        (
            "magic.las",
            [b"LASX".as_slice(), &las[4..]].concat(),
            "no `LASF` magic at offset 0",
        ),
        ("lying.las", las_lying, "the file holds 110000"),
        ("no_table.laz", laz_no_table, "LAZ chunk table missing"),
        ("cut.laz", laz[..laz.len() / 2].to_vec(), "LAZ chunk table missing"),
        (
            "magic.pcd",
            b"PLY\nFIELDS x y z\n".to_vec(),
            "line 1: unknown keyword `PLY`",
        ),
        (
            "lying.ply",
            ply("end_header\n1 2 3\n").into_bytes(),
            "ends after 1 of the 2 vertices",
        ),
        (
            "word.ply",
            ply("end_header\n1 2 3\n4 five 6\n").into_bytes(),
            "line 9 (vertex 1): cannot read y `five`",
        ),
        (
            "type.ply",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty half y\nend_header\n".to_vec(),
            "header line 5: unknown property type `half`",
        ),
        ("empty.ply", Vec::new(), "no `ply` magic at offset 0"),
        (
            "short.csv",
            b"x,y,z\n1,2,3\n4,5\n".to_vec(),
            "line 3: 2 values, expected 3",
        ),
        (
            "bin.pcd",
            b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 2\nDATA binary\n\0\0\0\0".to_vec(),
            "need 24 bytes from offset",
        ),
    ];
    for (name, bytes, what) in &cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).expect("write");
        let err = pcresample::io::read(&path, &Default::default())
            .expect_err(name)
            .to_string();
        assert!(err.contains(name) && err.contains(what), "{name}: {err}");
    }
    // NaN and infinite coordinates: skipped with a count, or refused with --strict.
    let path = dir.join("nan.ply");
    std::fs::write(&path, ply("end_header\n1 2 3\n4 inf 6\n")).expect("write");
    let t = read(&path);
    assert_eq!((t.len(), t.skipped), (1, 1));
    let strict = pcresample::io::ReadOptions {
        strict: true,
        ..Default::default()
    };
    let err = pcresample::io::read(&path, &strict).expect_err("strict").to_string();
    assert!(err.contains("nan.ply") && err.contains("the first is point 1"), "{err}");
}

/// Headers that claim absurd counts are refused without allocating for them.
#[test]
fn absurd_counts_are_errors_not_aborts() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = scratch("absurd");
    let huge = "1000000000000000";
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "huge.ply",
            format!("ply\nformat binary_little_endian 1.0\nelement vertex {huge}\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0"),
            "truncated",
        ),
        (
            "huge_ascii.ply",
            format!("ply\nformat ascii 1.0\nelement vertex {huge}\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n"),
            "ends after 1 of the",
        ),
        ("huge.pcd", format!("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS {huge}\nDATA binary\n\0\0\0\0"), "truncated"),
        (
            "wide.pcd",
            format!("FIELDS x y z f\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 {huge}\nPOINTS 1\nDATA ascii\n1 2 3 4\n"),
            "COUNT",
        ),
        (
            "overflow.pcd",
            format!("FIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nWIDTH {huge}{huge}\nHEIGHT 1\nDATA binary\n"),
            "",
        ),
    ];
    for (name, text, what) in &cases {
        let path = dir.join(name);
        std::fs::write(&path, text).expect("write");
        let err = pcresample::io::read(&path, &Default::default())
            .expect_err(name)
            .to_string();
        assert!(err.contains(name) && err.contains(what), "{name}: {err}");
    }
    let mut las = std::fs::read(shared_data("zurich.laz")).expect("laz");
    las[107..111].copy_from_slice(&u32::MAX.to_le_bytes());
    let path = dir.join("huge.laz");
    std::fs::write(&path, &las).expect("write");
    let err = pcresample::io::read(&path, &Default::default())
        .expect_err("laz")
        .to_string();
    assert!(err.contains("huge.laz"), "{err}");
}

/// Truncated and corrupted copies of real files give errors or points, never a panic.
#[test]
fn damaged_files_never_panic() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = scratch("damaged");
    let mut rng = pcresample::generate::SplitMix::new(11);
    for name in [
        "bun_zipper_res4.ply",
        "igea.ply",
        "bunny.pcd",
        "milk_color.pcd",
        "autzen_trim.las",
        "zurich.laz",
    ] {
        let bytes = std::fs::read(shared_data(name)).expect("read");
        let ext = name.rsplit('.').next().expect("ext");
        for k in 0..24 {
            let mut b = bytes.clone();
            if k % 2 == 0 {
                b.truncate(rng.below(bytes.len() as u64) as usize);
            } else {
                // Flip bytes in the header and the first records (LAZ: the first chunk,
                // where the arithmetic decoder's own checks panic in a debug build).
                for _ in 0..8 {
                    let at = rng.below(bytes.len().min(4096) as u64) as usize;
                    b[at] ^= 1 << rng.below(8);
                }
            }
            let path = dir.join(format!("d{k}.{ext}"));
            std::fs::write(&path, &b).expect("write");
            let got = std::panic::catch_unwind(|| pcresample::io::read(&path, &Default::default()).map(|t| t.len()));
            assert!(got.is_ok(), "{name}, variant {k}: the reader panicked");
            if let Ok(Err(e)) = got {
                assert!(e.to_string().contains(&format!("d{k}.{ext}")), "{e}");
            }
        }
    }
}

/// One flipped bit in a LAZ chunk (which trips the `laz` decoder's `debug_assert!` in a
/// debug build, and its I/O error in release) is an error naming the file, not a panic.
#[test]
fn a_flipped_bit_in_laz_is_an_error() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = scratch("laz_bit");
    let bytes = std::fs::read(shared_data("zurich.laz")).expect("laz");
    // Point data starts at 329 (8 bytes of chunk-table offset, then chunk 0, 188,052 bytes to
    // offset 188,389, per its chunk table); 200,000 lies in chunk 1, after the first 50,000
    // points. Each chunk decodes from its own bytes, so the error names the damaged chunk.
    for (at, reached) in [
        (400, "after 0 points"),
        (20_000, "after 0 points"),
        (200_000, "after 50000 points"),
    ] {
        let mut b = bytes.clone();
        b[at] ^= 1;
        let path = dir.join(format!("bit{at}.laz"));
        std::fs::write(&path, &b).expect("write");
        let got = std::panic::catch_unwind(|| pcresample::io::read(&path, &Default::default()).map(|t| t.len()));
        let err = got.expect("no panic").expect_err("corrupted").to_string();
        assert!(err.contains(&format!("bit{at}.laz")), "{err}");
        assert!(err.contains(reached), "{err}");
    }
}

#[test]
fn readers_report_their_progress() {
    if crate::common::no_shared_data() {
        return;
    }
    use pcresample::io::{read, Progress, ReadOptions};
    let watched = || ReadOptions {
        progress: Progress::watched(),
        ..Default::default()
    };
    // Every format ends at 1 (zurich.laz: 657k points through the las crate, in batches).
    for name in [
        "bun_zipper.ply",
        "igea.ply",
        "bunny.pcd",
        "room_scan1.pcd",
        "autzen_trim.las",
        "zurich.laz",
    ] {
        let options = watched();
        assert_eq!(options.progress.fraction(), 0.0, "{name}: starts at 0");
        read(&shared_data(name), &options).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(options.progress.fraction(), 1.0, "{name}: ends at 1");
    }
    // A file that ends early stops where the reader was: 65,536 of 200,000 declared vertices
    // (ascii PLY) and 2 × 65,536 of 300,000 (ascii PCD), the last updates before the end.
    let dir = scratch("progress");
    let rows = |n: usize| (0..n).map(|i| format!("{i} 0 1\n")).collect::<String>();
    let cases = [
        (
            "short.ply",
            format!("ply\nformat ascii 1.0\nelement vertex 200000\nproperty float x\nproperty float y\nproperty float z\nend_header\n{}", rows(100_000)),
            65_536.0 / 200_000.0,
        ),
        (
            "short.pcd",
            format!("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 300000\nHEIGHT 1\nPOINTS 300000\nDATA ascii\n{}", rows(140_000)),
            131_072.0 / 300_000.0,
        ),
    ];
    for (name, text, want) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).expect("write");
        let options = watched();
        let err = read(&path, &options).expect_err(name);
        let got = options.progress.fraction();
        assert!((got - want).abs() < 1e-5, "{name}: {got} after `{err}`");
    }
    // A text file reports bytes done: a short last chunk leaves it close to the end.
    let path = dir.join("bad.xyz");
    std::fs::write(&path, format!("{}1 2 x\n", rows(10_000))).expect("write");
    let options = watched();
    read(&path, &options).expect_err("a bad number on the last line");
    let got = options.progress.fraction();
    assert!(got > 0.75 && got < 1.0, "text: {got}");
}
