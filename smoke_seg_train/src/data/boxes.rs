//! Box labels: a folder of Pascal VOC XML files (one per image, as in the AI For Mankind set).

use std::path::{Path, PathBuf};

use super::{BBox, Labelled, Skipped};

#[derive(Debug, thiserror::Error)]
pub enum BoxError {
    #[error("cannot read {}: {message}", path.display())]
    Read { path: PathBuf, message: String },
    #[error("{}: {message}", path.display())]
    Format { path: PathBuf, message: String },
}

fn child_text<'a>(node: roxmltree::Node<'a, 'a>, name: &str) -> Option<&'a str> {
    node.children().find(|c| c.has_tag_name(name)).and_then(|c| c.text()).map(str::trim)
}

/// Parses one VOC annotation; `images` is the folder holding the images. Boxes of classes other
/// than `class` are ignored; boxes are clipped to the image and empty ones dropped.
pub fn parse_voc(xml: &str, path: &Path, images: &Path, class: &str) -> Result<Labelled, BoxError> {
    let fmt = |message: String| BoxError::Format { path: path.into(), message };
    let doc = roxmltree::Document::parse(xml).map_err(|e| fmt(format!("not valid XML ({e})")))?;
    let root = doc.root_element();
    if !root.has_tag_name("annotation") {
        return Err(fmt("the root element is not <annotation>".into()));
    }
    let filename = child_text(root, "filename").ok_or_else(|| fmt("no <filename>".into()))?;
    let size = root.children().find(|c| c.has_tag_name("size")).ok_or_else(|| fmt("no <size>".into()))?;
    let dim = |n: &str| -> Result<u32, BoxError> {
        child_text(size, n)
            .and_then(|t| t.parse::<f32>().ok())
            .map(|v| v as u32)
            .filter(|v| *v > 0)
            .ok_or_else(|| fmt(format!("bad <size><{n}>")))
    };
    let (width, height) = (dim("width")?, dim("height")?);
    let mut boxes = Vec::new();
    for obj in root.children().filter(|c| c.has_tag_name("object")) {
        if child_text(obj, "name").is_some_and(|n| n != class) {
            continue;
        }
        let bb = obj
            .children()
            .find(|c| c.has_tag_name("bndbox"))
            .ok_or_else(|| fmt("an <object> has no <bndbox>".into()))?;
        let coord = |n: &str| -> Result<f32, BoxError> {
            child_text(bb, n)
                .and_then(|t| t.parse::<f32>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| fmt(format!("bad <bndbox><{n}>")))
        };
        let b = BBox {
            x0: coord("xmin")?.clamp(0.0, width as f32),
            y0: coord("ymin")?.clamp(0.0, height as f32),
            x1: (coord("xmax")? + 1.0).clamp(0.0, width as f32),
            y1: (coord("ymax")? + 1.0).clamp(0.0, height as f32),
        };
        if b.area() > 0.0 {
            boxes.push(b);
        }
    }
    let name = Path::new(filename).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    Ok(Labelled { name, image: images.join(filename), width, height, boxes })
}

/// Reads every `*.xml` of `dir` (sorted). Unreadable or corrupt files are skipped and listed.
pub fn read_voc_dir(dir: &Path, images: &Path, class: &str) -> Result<(Vec<Labelled>, Vec<Skipped>), BoxError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| BoxError::Read { path: dir.into(), message: e.to_string() })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "xml"))
        .collect();
    files.sort();
    let (mut ok, mut skipped) = (Vec::new(), Vec::new());
    for f in files {
        match std::fs::read_to_string(&f)
            .map_err(|e| e.to_string())
            .and_then(|t| parse_voc(&t, &f, images, class).map_err(|e| e.to_string()))
        {
            Ok(l) => ok.push(l),
            Err(reason) => skipped.push(Skipped { path: f, reason }),
        }
    }
    Ok((ok, skipped))
}

#[cfg(test)]
mod tests {
    use super::*;

    const VOC: &str = "<annotation><filename>a.jpg</filename><size><width>640</width><height>480</height><depth>3</depth></size>\
        <object><name>smoke</name><bndbox><xmin>589.0</xmin><ymin>162.0</ymin><xmax>639.0</xmax><ymax>274.0</ymax></bndbox></object>\
        <object><name>cloud</name><bndbox><xmin>1</xmin><ymin>1</ymin><xmax>5</xmax><ymax>5</ymax></bndbox></object></annotation>";

    #[test]
    fn voc_boxes_are_read_and_clipped() {
        let l = parse_voc(VOC, Path::new("a.xml"), Path::new("/img"), "smoke").expect("parse");
        assert_eq!((l.name.as_str(), l.width, l.height), ("a", 640, 480));
        assert_eq!(l.image, Path::new("/img/a.jpg"));
        assert_eq!(
            l.boxes,
            vec![BBox { x0: 589.0, y0: 162.0, x1: 640.0, y1: 275.0 }],
            "inclusive max, clipped; other classes ignored"
        );
    }

    #[test]
    fn corrupt_voc_files_are_errors_naming_the_file() {
        for bad in ["<annotation><filename>a.jpg", "<annotation><filename>a.jpg</filename></annotation>", "<other/>"] {
            let e = parse_voc(bad, Path::new("broken.xml"), Path::new("."), "smoke").expect_err("corrupt").to_string();
            assert!(e.contains("broken.xml"), "{e}");
        }
    }
}
