//! `tson render` as a user runs it: pictures of any size resampled from the maps, an automatic
//! exposure that keeps a glossy sample at its mirror geometry from turning white, and bad sizes and
//! exposures refused naming the flag, with nothing written.

use std::path::Path;
use std::process::{Command, Output};

fn tson(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tson")).current_dir(dir).args(args).output().expect("run tson")
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let o = tson(dir, args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

fn png(path: &Path) -> image::RgbImage {
    image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgb8()
}

/// A glossy tile (σ 0.1064, k 0.314), 24 × 24 texels, fitted on the CPU.
fn glossy_maps(dir: &Path) {
    ok(dir, &["simulate", "--preset", "smooth-tile", "--size", "24", "--noise", "0", "--out", "tile"]);
    ok(dir, &["fit", "tile", "--out", "maps", "--backend", "cpu"]);
}

#[test]
fn pictures_of_any_size_and_an_exposure_that_keeps_the_highlight() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    glossy_maps(d);
    let mirror = ["--light", "45,180", "--view", "45,0"];
    let render = |extra: &[&str], out: &str| {
        let mut args = vec!["render", "maps"];
        args.extend(mirror);
        args.extend(extra);
        args.extend(["--out", out]);
        let printed = ok(d, &args);
        (png(&d.join(out)), printed)
    };

    // One pixel per texel, and three times the size through nearest resampling: with distant
    // light every pixel of a texel is lit alike, so each texel is repeated over 3 × 3 pixels.
    let (one, _) = render(&["--exposure", "2"], "one.png");
    assert_eq!(one.dimensions(), (24, 24));
    let (three, printed) = render(&["--exposure", "2", "--size", "72", "--resample", "nearest"], "three.png");
    assert_eq!(three.dimensions(), (72, 72));
    assert!(printed.starts_with("rendered 72×72 pixels from 24×24 texels (nearest)"), "{printed}");
    for (x, y, p) in three.enumerate_pixels() {
        assert_eq!(p, one.get_pixel(x / 3, y / 3), "({x}, {y})");
    }
    // Bilinear and bicubic: the same picture, smoother; the size as asked, W alone keeping the
    // aspect ratio.
    for (filter, size, want) in [("bilinear", "72", (72, 72)), ("bicubic", "60x30", (60, 30))] {
        let (p, _) = render(&["--exposure", "2", "--size", size, "--resample", filter], &format!("{filter}.png"));
        assert_eq!(p.dimensions(), want, "{filter}");
        let mean = |i: &image::RgbImage| i.pixels().map(|p| f64::from(p[1])).sum::<f64>() / i.pixels().len() as f64;
        assert!((mean(&p) - mean(&one)).abs() < 12.0, "{filter}: mean {} against {}", mean(&p), mean(&one));
    }

    // At the mirror geometry the glaze is far brighter than a fixed exposure of 2 can show: most
    // of it clips to white. The default (auto) clips only the brightest 1 % (with the pixels that
    // round to 255 beside them, 2 % at most) and says what it chose.
    let white = |i: &image::RgbImage| {
        i.pixels().filter(|p| p.0.iter().all(|&c| c == 255)).count() as f64 / i.pixels().len() as f64
    };
    assert!(white(&one) > 0.5, "exposure 2: {:.2} of the pixels white", white(&one));
    let (auto, printed) = render(&[], "auto.png");
    assert!(white(&auto) <= 0.02, "auto: {:.3} of the pixels white", white(&auto));
    assert!(printed.contains("(auto: the 99th percentile at white)"), "{printed}");
    let brightest = auto.pixels().map(|p| *p.0.iter().max().unwrap()).max().unwrap();
    assert!(brightest >= 250, "auto: the brightest pixel is {brightest}, not near white");
}

#[test]
fn bad_sizes_and_exposures_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    glossy_maps(d);
    for (flag, value) in [
        ("--size", "0"),
        ("--size", "10x"),
        ("--size", "1.5"),
        ("--size", "20000"),
        ("--size", "16384x16384"),
        ("--exposure", "0"),
        ("--exposure", "-2"),
        ("--exposure", "inf"),
        ("--exposure", "bright"),
    ] {
        let o = tson(d, &["render", "maps", "--light", "30,180", "--view", "0,0", flag, value, "--out", "bad.png"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(err.contains(flag) && err.contains(value), "{flag} {value}: {err}");
        assert!(o.stdout.is_empty() && !d.join("bad.png").exists(), "{flag} {value}");
    }
}
