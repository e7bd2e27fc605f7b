//! Every scan in ../shared/data loads with the count of valid points its README gives.

use crate::common::shared_data;

#[test]
fn every_shared_scan_loads() {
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
    ];
    for (name, count) in expected {
        let path = shared_data(name);
        let pts = pcresample::io::read_points(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(pts.len(), count, "{name}: valid points");
        assert!(pts.iter().all(|p| p.iter().all(|c| c.is_finite())), "{name}: finite");
    }
    // Spot checks against the README's bounding boxes.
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
