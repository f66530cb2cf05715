"""Golden CDR check against rosbags, driven by the Rust test `golden_cdr`.

For every `<case>.json` ({"type": ..., "value": ...}) in the directory given:
  * writes `<case>.py.cdr`: rosbags' serialize_cdr of the value;
  * reads `<case>.rust.cdr` (written by the Rust types), decodes it with rosbags and writes the
    decoded value as `<case>.back.json`.
"""
import json
import sys
from pathlib import Path

from rosbags_types import from_json, to_json, typestore


def main(folder):
    ts = typestore()
    n = 0
    for case in sorted(Path(folder).glob("*.json")):
        if case.name.endswith(".back.json"):
            continue
        spec = json.loads(case.read_text())
        typename = spec["type"]
        msg = from_json(ts, typename, spec["value"])
        stem = case.with_suffix("")
        stem.with_suffix(".py.cdr").write_bytes(bytes(ts.serialize_cdr(msg, typename)))
        rust_bytes = stem.with_suffix(".rust.cdr").read_bytes()
        back = ts.deserialize_cdr(rust_bytes, typename)
        stem.with_suffix(".back.json").write_text(json.dumps(to_json(ts, typename, back)))
        n += 1
    print(n)


if __name__ == "__main__":
    main(sys.argv[1])
