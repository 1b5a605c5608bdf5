#!/usr/bin/env python3
"""Changes configuration keys in the header of an fds-gpu checkpoint, for probes that go
on from a saved state with one option changed (`fds-gpu resume` takes only --t-end).

Usage: python3 scripts/checkpoint-set.py DIR/checkpoint.bin key=JSON [key=JSON ...]
e.g.   python3 scripts/checkpoint-set.py /tmp/run/checkpoint.bin 'energy-law="surface"' \
           'out="/tmp/run"'

The keys are those of the run's config.toml (kebab-case); the values are JSON. The layout
is docs/design.md's: b"FDSCKPT1", u64 LE header length, the JSON header, the binary state
(left untouched). Copy the run directory first: the file is rewritten in place.
"""
import json
import struct
import sys


def main() -> int:
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    path = sys.argv[1]
    data = open(path, "rb").read()
    if data[:8] != b"FDSCKPT1":
        print(f"{path}: not an fds-gpu checkpoint (bad magic)", file=sys.stderr)
        return 1
    n = struct.unpack("<Q", data[8:16])[0]
    header = json.loads(data[16 : 16 + n])
    config = header["config"]
    for kv in sys.argv[2:]:
        key, sep, value = kv.partition("=")
        if not sep or key not in config:
            print(f"{kv}: expected key=JSON with a key of the run's config "
                  f"({', '.join(sorted(config))})", file=sys.stderr)
            return 1
        config[key] = json.loads(value)
    text = json.dumps(header, separators=(",", ":")).encode()
    open(path, "wb").write(data[:8] + struct.pack("<Q", len(text)) + text + data[16 + n :])
    for kv in sys.argv[2:]:
        key = kv.partition("=")[0]
        print(f"{key} = {json.dumps(config[key])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
