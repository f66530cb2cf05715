"""OpenCV as the reference for the node's image conversions and bearings (tests/integration/cameras.rs).

  encodings OUT            random frames in every converted encoding (OUT/<name>.in) and OpenCV's RGB
                           of each (OUT/<name>.want); OUT/manifest.json lists them
  frame-bag JPEG OUT       one real frame in every encoding, converted by OpenCV, and beside each the
                           rgb8 (mono8) frame of OpenCV's decoding of it, as a rosbag2 bag of
                           sensor_msgs/Image (a topic each, a second apart); prints the manifest
  mask-ious BAG MANIFEST   IoU of each encoding's published mask with its OpenCV-decoded twin's, and
                           with the original rgb8 (mono8) frame's (what the lossy encodings cost), JSON
  undistort OUT            cameras with strong plumb_bob and equidistant distortion, pixels, and
                           OpenCV's undistorted normalised coordinates (undistortPointsIter, fisheye),
                           also through a rectification (R, P) for the rectified-image check
"""
import json
import sys
from pathlib import Path

import cv2
import numpy as np

# ROS bayer_<pattern> -> OpenCV's code (OpenCV names a mosaic by its second row's first two sites)
BAYER = {"rggb": cv2.COLOR_BayerBG2RGB, "bggr": cv2.COLOR_BayerRG2RGB,
         "gbrg": cv2.COLOR_BayerGR2RGB, "grbg": cv2.COLOR_BayerGB2RGB}
# parity (x, y) of red in each pattern
RED = {"rggb": (0, 0), "grbg": (1, 0), "gbrg": (0, 1), "bggr": (1, 1)}


def to8(x16):
    """OpenCV's 16-bit to 8-bit: saturate_cast(v / 256), rounded."""
    return cv2.convertScaleAbs(x16, alpha=1.0 / 256.0)


def rows(buf, h, row_bytes, step):
    """Packed rows padded to `step` bytes (padding 0xEE)."""
    out = np.full((h, step), 0xEE, np.uint8)
    out[:, :row_bytes] = buf.reshape(h, row_bytes)
    return out


def random_cases(rng, w, h):
    """(name, encoding, width, height, step, big_endian, data bytes, OpenCV's RGB) of random pixels."""
    cases = []
    u8 = lambda *s: rng.integers(0, 256, s, dtype=np.uint8)
    u16 = lambda *s: rng.integers(0, 65536, s, dtype=np.uint16)
    for enc, code in [("yuv422_yuy2", cv2.COLOR_YUV2RGB_YUY2), ("yuyv", cv2.COLOR_YUV2RGB_YUY2),
                      ("uyvy", cv2.COLOR_YUV2RGB_UYVY), ("yuv422", cv2.COLOR_YUV2RGB_UYVY)]:
        src = u8(h, w, 2)
        step = w * 2 + 6
        cases.append((enc, enc, w, h, step, False, rows(src, h, w * 2, step), cv2.cvtColor(src, code)))
    nv21 = u8(h * 3 // 2, w)
    cases.append(("nv21", "nv21", w, h, w, False, nv21, cv2.cvtColor(nv21, cv2.COLOR_YUV2RGB_NV21)))
    # nv24: full-resolution chroma (U V) whose 2x2 blocks agree, so that OpenCV's NV12 of the
    # subsampled chroma is the reference
    y, uv = u8(h, w), u8(h // 2, w // 2, 2)
    full = np.repeat(np.repeat(uv, 2, axis=0), 2, axis=1).reshape(h, w * 2)
    nv12 = np.concatenate([y, uv.reshape(h // 2, w)], axis=0)
    step = w + 2
    nv24 = np.concatenate([rows(y, h, w, step), rows(full, h, 2 * w, 2 * step).reshape(h * 2, step)], axis=0)
    cases.append(("nv24", "nv24", w, h, step, False, nv24, cv2.cvtColor(nv12, cv2.COLOR_YUV2RGB_NV12)))
    for pattern, code in BAYER.items():
        m8 = u8(h, w)
        cases.append((f"bayer_{pattern}8", f"bayer_{pattern}8", w, h, w + 3, False, rows(m8, h, w, w + 3),
                      cv2.cvtColor(m8, code)))
        m16 = u16(h, w)
        be = pattern == "gbrg"
        raw = m16.astype(">u2" if be else "<u2").view(np.uint8)
        cases.append((f"bayer_{pattern}16", f"bayer_{pattern}16", w, h, 2 * w, be, raw,
                      to8(cv2.cvtColor(m16, code))))
    for enc, ch, code in [("mono16", 1, cv2.COLOR_GRAY2RGB), ("16UC1", 1, cv2.COLOR_GRAY2RGB),
                          ("rgb16", 3, None), ("bgr16", 3, cv2.COLOR_BGR2RGB), ("16UC3", 3, cv2.COLOR_BGR2RGB),
                          ("rgba16", 4, cv2.COLOR_RGBA2RGB), ("bgra16", 4, cv2.COLOR_BGRA2RGB)]:
        x = u16(h, w, ch)
        for be in (False, True):
            raw = x.astype(">u2" if be else "<u2").view(np.uint8).reshape(h, w * ch * 2)
            want = to8(x).reshape(h, w, ch) if ch > 1 else to8(x)
            want = want if code is None else cv2.cvtColor(want, code)
            step = w * ch * 2 + 4
            cases.append((f"{enc}_{'be' if be else 'le'}", enc, w, h, step, be, rows(raw, h, w * ch * 2, step), want))
    for enc, ch, code in [("8UC1", 1, cv2.COLOR_GRAY2RGB), ("8UC3", 3, cv2.COLOR_BGR2RGB), ("8UC4", 4, cv2.COLOR_BGRA2RGB)]:
        x = u8(h, w, ch)
        cases.append((enc, enc, w, h, w * ch, False, x, cv2.cvtColor(x if ch > 1 else x.reshape(h, w), code)))
    return cases


def encodings(out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(27)
    manifest = []
    for size in [(38, 26), (640, 480)]:
        for name, enc, w, h, step, be, data, want in random_cases(rng, *size):
            name = f"{name}_{w}x{h}"
            assert want.shape == (h, w, 3), (name, want.shape)
            (out / f"{name}.in").write_bytes(np.ascontiguousarray(data).tobytes())
            (out / f"{name}.want").write_bytes(np.ascontiguousarray(want).tobytes())
            manifest.append(dict(name=name, encoding=enc, width=w, height=h, step=step, big_endian=be))
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1))
    print(json.dumps(dict(cases=len(manifest))))


def real_frame_encodings(bgr):
    """(encoding, step, big_endian, pixels, OpenCV's decoding of them: rgb8 or mono8 pixels) of one
    BGR frame in every encoding, each converted by OpenCV (the Bayer mosaics sampled from it)."""
    h, w = bgr.shape[:2]
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    out = [("rgb8", w * 3, False, rgb, rgb), ("mono8", w, False, grey, grey),
           ("bgr8", w * 3, False, bgr, rgb), ("8UC3", w * 3, False, bgr, rgb), ("8UC1", w, False, grey, grey)]
    for enc, there, back in [("yuv422_yuy2", cv2.COLOR_BGR2YUV_YUY2, cv2.COLOR_YUV2RGB_YUY2),
                             ("yuyv", cv2.COLOR_BGR2YUV_YUY2, cv2.COLOR_YUV2RGB_YUY2),
                             ("uyvy", cv2.COLOR_BGR2YUV_UYVY, cv2.COLOR_YUV2RGB_UYVY),
                             ("yuv422", cv2.COLOR_BGR2YUV_UYVY, cv2.COLOR_YUV2RGB_UYVY)]:
        packed = cv2.cvtColor(bgr, there)
        out.append((enc, w * 2, False, packed, cv2.cvtColor(packed, back)))
    i420 = cv2.cvtColor(bgr, cv2.COLOR_BGR2YUV_I420)
    y, u, v = i420[:h], i420[h:h + h // 4].reshape(h // 2, w // 2), i420[h + h // 4:].reshape(h // 2, w // 2)
    nv21 = np.concatenate([y, np.stack([v, u], axis=-1).reshape(h // 2, w)])
    out.append(("nv21", w, False, nv21, cv2.cvtColor(nv21, cv2.COLOR_YUV2RGB_NV21)))
    uv = np.repeat(np.repeat(np.stack([u, v], axis=-1), 2, axis=0), 2, axis=1).reshape(h, 2 * w)
    nv12 = np.concatenate([y, np.stack([u, v], axis=-1).reshape(h // 2, w)])
    out.append(("nv24", w, False, np.concatenate([y, uv.reshape(2 * h, w)]), cv2.cvtColor(nv12, cv2.COLOR_YUV2RGB_NV12)))
    for pattern, (rx, ry) in RED.items():
        mosaic = rgb[..., 1].copy()
        mosaic[ry::2, rx::2] = rgb[ry::2, rx::2, 0]
        mosaic[1 - ry::2, 1 - rx::2] = rgb[1 - ry::2, 1 - rx::2, 2]
        out.append((f"bayer_{pattern}8", w, False, mosaic, cv2.cvtColor(mosaic, BAYER[pattern])))
        m16 = mosaic.astype(np.uint16) * 257
        be = pattern == "bggr"
        out.append((f"bayer_{pattern}16", 2 * w, be, m16.astype(">u2" if be else "<u2"),
                    to8(cv2.cvtColor(m16, BAYER[pattern]))))
    g16, rgb16, bgr16 = (x.astype(np.uint16) * 257 for x in (grey, rgb, bgr))
    out.append(("mono16", 2 * w, False, g16.astype("<u2"), to8(g16)))
    out.append(("rgb16", 6 * w, True, rgb16.astype(">u2"), to8(rgb16)))
    out.append(("bgr16", 6 * w, False, bgr16.astype("<u2"), cv2.cvtColor(to8(bgr16), cv2.COLOR_BGR2RGB)))
    return out


def topic_of(encoding):
    return f"/cam_{encoding}/image_raw"


def frame_bag(jpeg, out):
    """Each encoding's frame, and an rgb8 (mono8) frame of OpenCV's decoding of it, 1000 s later."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    Image, Header, Time = (ts.types[t] for t in ("sensor_msgs/msg/Image", "std_msgs/msg/Header",
                                                  "builtin_interfaces/msg/Time"))
    bgr = cv2.imread(jpeg)
    bgr = cv2.resize(bgr, (960, 640), interpolation=cv2.INTER_AREA)
    h, w = bgr.shape[:2]
    manifest = []
    with Writer(Path(out), version=9, storage_plugin=StoragePlugin.MCAP) as wr:
        def write(topic, sec, enc, step, be, pixels):
            data = np.ascontiguousarray(pixels).view(np.uint8).reshape(-1)
            msg = Image(header=Header(stamp=Time(sec=sec, nanosec=0), frame_id="camera_optical_frame"),
                        height=h, width=w, encoding=enc, is_bigendian=int(be), step=step, data=data)
            conn = wr.add_connection(topic, "sensor_msgs/msg/Image", typestore=ts)
            wr.write(conn, sec * 10**9, ts.serialize_cdr(msg, "sensor_msgs/msg/Image"))

        items = real_frame_encodings(bgr)
        for i, (enc, step, be, pixels, _) in enumerate(items):
            write(topic_of(enc), 1_700_000_000 + i, enc, step, be, pixels)
        for i, (enc, _, _, _, decoded) in enumerate(items):
            ref = "rgb8" if decoded.ndim == 3 else "mono8"
            write(f"/ref_{enc}/image_raw", 1_700_001_000 + i, ref, w * (3 if ref == "rgb8" else 1), False, decoded)
            manifest.append(dict(encoding=enc, stamp=1_700_000_000 + i, reference=ref,
                                 reference_stamp=1_700_001_000 + i, original_stamp=1_700_000_000 + (0 if ref == "rgb8" else 1)))
    print(json.dumps(manifest))


def mask_ious(bag, manifest):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    manifest = json.loads(Path(manifest).read_text())
    masks = {}
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        conns = [c for c in r.connections if c.topic.endswith("/mask")]
        for conn, _, raw in r.messages(connections=conns):
            m = r.deserialize(raw, conn.msgtype)
            masks[m.header.stamp.sec] = np.asarray(m.data, np.uint8).reshape(m.height, m.width) > 127
    def iou(a, b):
        union = np.logical_or(a, b).sum()
        return float(np.logical_and(a, b).sum() / union) if union else 1.0

    out = {}
    for e in manifest:
        mask, ref, orig = (masks.get(e[k]) for k in ("stamp", "reference_stamp", "original_stamp"))
        if mask is None or ref is None or orig is None:
            out[e["encoding"]] = dict(mask=mask is not None, iou=None)
            continue
        out[e["encoding"]] = dict(mask=True, smoke_pixels=int(mask.sum()), iou=iou(mask, ref), reference=e["reference"],
                                  iou_with_original=iou(mask, orig))
    print(json.dumps(out))


def projected_pixels(project, w, h, reach):
    """Pixels of rays on a grid of directions up to `reach` radians off axis (a circle), projected
    by the camera's own model (`project`: normalised 3-D rays to pixels), kept inside the frame."""
    az, el = np.meshgrid(np.linspace(-reach, reach, 25), np.linspace(-reach, reach, 25))
    keep = np.hypot(az, el) <= reach
    rays = np.stack([np.tan(az[keep]), np.tan(el[keep]), np.ones(keep.sum())], axis=-1).reshape(-1, 1, 3)
    px = project(rays).reshape(-1, 2)
    inside = (px[:, 0] >= 0) & (px[:, 0] <= w - 1) & (px[:, 1] >= 0) & (px[:, 1] <= h - 1)
    return px[inside].reshape(-1, 1, 2)


def undistort(out):
    rng = np.random.default_rng(26)
    w, h = 1280, 800
    K = np.array([[700.0, 0, 651.3], [0, 705.0, 388.7], [0, 0, 1]])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 500, 1e-15)
    zero = np.zeros(3)
    cams = []
    # plumb_bob: strong barrel (k1 -0.35, a wide lens: 40 pixels of bending at 30 degrees off
    # axis) with tangential terms and k3; then pincushion. Pixels where the model is one to one.
    for d in ([-0.35, 0.12, 0.0012, -0.0008, -0.02], [0.18, -0.05, -0.001, 0.0015, 0.01]):
        dist = np.array(d)
        pts = projected_pixels(lambda r: cv2.projectPoints(r, zero, zero, K, dist)[0], w, h, np.radians(50))
        norm = cv2.undistortPointsIter(pts, K, dist, None, None, crit).reshape(-1, 2)
        cams.append(dict(model="plumb_bob", d=d, k=K.ravel().tolist(), pixels=pts.reshape(-1, 2).tolist(),
                         norm=norm.tolist()))
    # equidistant (fisheye): a 160-degree lens
    Kf = np.array([[420.0, 0, 640.5], [0, 421.0, 399.2], [0, 0, 1]])
    for d in ([-0.02, 0.011, -0.006, 0.001], [0.08, -0.03, 0.01, -0.002]):
        dist = np.array(d)
        pts = projected_pixels(lambda r: cv2.fisheye.projectPoints(r, zero, zero, Kf, dist)[0], w, h, np.radians(80))
        norm = cv2.fisheye.undistortPoints(pts, Kf, dist, criteria=crit).reshape(-1, 2)
        cams.append(dict(model="equidistant", d=d, k=Kf.ravel().tolist(), pixels=pts.reshape(-1, 2).tolist(),
                         norm=norm.tolist()))
    # a rectified camera (R, P of a stereo pair's left camera): pixels of the rectified image,
    # found by OpenCV from the raw pixels, must give the raw pixels' rays
    R, _ = cv2.Rodrigues(rng.normal(0, 0.03, 3))
    P = np.array([[650.0, 0, 640.0, 0], [0, 650.0, 400.0, 0], [0, 0, 1, 0]])
    d = [-0.3, 0.09, 0.0005, -0.0004, -0.01]
    dist = np.array(d)
    raw = projected_pixels(lambda r: cv2.projectPoints(r, zero, zero, K, dist)[0], w, h, np.radians(40))
    raw_norm = cv2.undistortPointsIter(raw, K, dist, None, None, crit).reshape(-1, 2)
    rect_px = cv2.undistortPointsIter(raw, K, dist, R, P, crit).reshape(-1, 2)
    rectified = dict(model="plumb_bob", d=d, k=K.ravel().tolist(), r=R.ravel().tolist(), p=P.ravel().tolist(),
                     raw_pixels=raw.reshape(-1, 2).tolist(), raw_norm=raw_norm.tolist(), rect_pixels=rect_px.tolist())
    Path(out).write_text(json.dumps(dict(width=w, height=h, cameras=cams, rectified=rectified)))
    print(json.dumps(dict(cameras=len(cams), points=[len(c["pixels"]) for c in cams])))


if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    {"encodings": encodings, "frame-bag": frame_bag, "mask-ious": mask_ious, "undistort": undistort}[cmd](*args)
