use super::*;

fn sample() -> Figure {
    let a = Chart::new("trajectory", "x (m)", "y (m)")
        .line(
            "path A",
            Colour::RED,
            (0..50)
                .map(|k| (k as f64 * 0.2, (k as f64 * 0.1).sin()))
                .collect(),
        )
        .line(
            "path B",
            Colour::BLUE,
            vec![(0.0, 0.0), (f64::NAN, 1.0), (5.0, 0.5), (9.0, 0.2)],
        )
        .markers("stops", Colour::BLACK, Shape::Cross, vec![(3.0, 0.2)])
        .circle("obstacle", Colour::GREY, (7.0, 0.0), 0.4);
    let mut a = a;
    a.equal_axes = true;
    let b = Chart::new("speed", "t (s)", "v (m/s)").line(
        "v",
        Colour::GREEN,
        vec![(0.0, 0.0), (1.0, 1.0)],
    );
    Figure::new("a figure", vec![a, b], 2)
}

/// The SVG is well-formed XML with one path per drawn line segment, and its texts carry the
/// legend labels and titles (so the text went through the committed font's metrics).
#[test]
fn svg_is_valid_xml_with_the_series() {
    let svg = sample().to_svg().unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("well-formed SVG");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let texts: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(str::to_string))
        .collect();
    for want in [
        "a figure",
        "trajectory",
        "speed",
        "path A",
        "path B",
        "stops",
        "obstacle",
        "v",
    ] {
        assert!(
            texts.iter().any(|t| t.trim() == want),
            "{want} missing from {texts:?}"
        );
    }
    // path B has a NaN in it: two segments, never a line through NaN.
    assert!(!svg.contains("NaN"), "NaN written into the SVG");
    let red = svg.matches("#D62728").count();
    assert!(red >= 2, "the red line and its legend entry: {red}");
}

/// The PNG decodes, has the figure's size, and is not blank: the centre of the title band has dark pixels
/// (text drawn with the compiled-in font), while an all-white figure (the negative control)
/// has none there.
#[test]
fn png_decodes_with_the_size_and_drawn_text() {
    let dir = std::env::temp_dir().join(format!("stack-plot-test-{}", std::process::id()));
    let [svg, png] = sample().save(&dir, "fig").unwrap();
    assert!(svg.exists());
    let dark = |path: &Path| -> (u32, u32, usize) {
        let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        let ch = info.color_type.samples();
        let w = info.width as usize;
        // The centre half of the top 30 rows: where a centred title is, away from tick labels.
        let n = (0..30)
            .flat_map(|row| (w / 4..3 * w / 4).map(move |x| (row * w + x) * ch))
            .filter(|&i| buf[i..i + 3].iter().all(|&c| c < 128))
            .count();
        (info.width, info.height, n)
    };
    let f = sample();
    let (w, h, n) = dark(&png);
    assert_eq!((w, h), f.size());
    assert!(n > 50, "title text pixels: {n}");
    let blank = Figure::new("", vec![Chart::default()], 1);
    let p2 = dir.join("blank.png");
    blank.write_png(&p2).unwrap();
    let (_, _, n2) = dark(&p2);
    assert_eq!(
        n2, 0,
        "a figure without a title has no dark pixels in its top band"
    );
    if std::env::var_os("STACK_PLOT_KEEP").is_none() {
        std::fs::remove_dir_all(&dir).ok();
    }
}

#[test]
fn bounds_cover_circles_and_skip_nan() {
    let c = Chart::new("", "", "")
        .line(
            "",
            Colour::RED,
            vec![(0.0, 0.0), (f64::NAN, 100.0), (1.0, 1.0)],
        )
        .circle("", Colour::GREY, (5.0, 0.0), 1.0);
    let ((x0, x1), (y0, y1)) = c.bounds();
    assert!(
        x0 < 0.0 && x1 > 6.0 && y0 < -1.0 && y1 > 1.0 && y1 < 2.0,
        "{x0} {x1} {y0} {y1}"
    );
}

/// A directory that cannot be created is a one-line error naming it.
#[test]
fn an_uncreatable_directory_is_named() {
    let file = std::env::temp_dir().join(format!("stack-plot-file-{}", std::process::id()));
    std::fs::write(&file, "not a directory").unwrap();
    let dir = file.join("sub");
    let e = sample().save(&dir, "fig").unwrap_err().to_string();
    std::fs::remove_file(&file).ok();
    assert!(
        e.starts_with(&format!("{}: cannot create: ", dir.display())),
        "{e}"
    );
    assert!(!e.contains('\n'), "{e}");
}
