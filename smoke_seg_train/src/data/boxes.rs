//! Box labels: a folder of Pascal VOC XML files (one per image, as in the AI For Mankind set)
//! or a COCO JSON file.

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

/// Reads a COCO JSON file (`images`, `annotations` with `bbox` = [x, y, w, h], `categories`);
/// keeps the boxes of the category named `class`.
pub fn read_coco(path: &Path, images: &Path, class: &str) -> Result<Vec<Labelled>, BoxError> {
    let fmt = |message: String| BoxError::Format { path: path.into(), message };
    let text =
        std::fs::read_to_string(path).map_err(|e| BoxError::Read { path: path.into(), message: e.to_string() })?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| fmt(format!("not valid JSON ({e})")))?;
    let cat = v["categories"]
        .as_array()
        .and_then(|c| c.iter().find(|c| c["name"] == class))
        .and_then(|c| c["id"].as_i64())
        .ok_or_else(|| fmt(format!("no category named {class:?}")))?;
    let mut out: Vec<Labelled> = Vec::new();
    let mut by_id = std::collections::HashMap::new();
    for img in v["images"].as_array().ok_or_else(|| fmt("no images array".into()))? {
        let (Some(id), Some(file), Some(w), Some(h)) =
            (img["id"].as_i64(), img["file_name"].as_str(), img["width"].as_u64(), img["height"].as_u64())
        else {
            return Err(fmt(format!("image entry without id, file_name, width and height: {img}")));
        };
        let name = Path::new(file).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        by_id.insert(id, out.len());
        out.push(Labelled { name, image: images.join(file), width: w as u32, height: h as u32, boxes: vec![] });
    }
    for a in v["annotations"].as_array().ok_or_else(|| fmt("no annotations array".into()))? {
        if a["category_id"].as_i64() != Some(cat) {
            continue;
        }
        let Some(&i) = a["image_id"].as_i64().and_then(|id| by_id.get(&id)) else {
            return Err(fmt(format!("annotation for an unknown image: {a}")));
        };
        let bb: Vec<f32> = a["bbox"]
            .as_array()
            .map(|b| b.iter().filter_map(|x| x.as_f64()).map(|x| x as f32).collect())
            .unwrap_or_default();
        if bb.len() != 4 {
            return Err(fmt(format!("bbox is not [x, y, w, h]: {a}")));
        }
        let (w, h) = (out[i].width as f32, out[i].height as f32);
        let b = BBox {
            x0: bb[0].clamp(0.0, w),
            y0: bb[1].clamp(0.0, h),
            x1: (bb[0] + bb[2]).clamp(0.0, w),
            y1: (bb[1] + bb[3]).clamp(0.0, h),
        };
        if b.area() > 0.0 {
            out[i].boxes.push(b);
        }
    }
    Ok(out)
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

    #[test]
    fn coco_boxes_are_read() {
        let dir = std::env::temp_dir().join(format!("coco_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let p = dir.join("c.json");
        std::fs::write(&p, r#"{"images":[{"id":7,"file_name":"x.jpg","width":100,"height":50}],
            "annotations":[{"image_id":7,"category_id":1,"bbox":[10,5,20,10]},{"image_id":7,"category_id":2,"bbox":[0,0,5,5]}],
            "categories":[{"id":1,"name":"smoke"},{"id":2,"name":"fire"}]}"#).expect("write");
        let v = read_coco(&p, Path::new("/i"), "smoke").expect("coco");
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].boxes, vec![BBox { x0: 10.0, y0: 5.0, x1: 30.0, y1: 15.0 }]);
        std::fs::write(&p, "{").expect("write");
        assert!(read_coco(&p, Path::new("/i"), "smoke").expect_err("bad").to_string().contains("c.json"));
    }
}
