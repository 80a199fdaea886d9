"""Validates Foxglove messages against Foxglove's own JSON schemas (from its npm package,
extracted by scripts/setup into .deps/foxglove-schemas), with the jsonschema package.

  python3 scripts/validate_foxglove.py SCHEMA_DIR < MESSAGES

MESSAGES: one message per line, `<schema name>\\t<JSON>` (e.g. `foxglove.FrameTransforms\\t{...}`).
Prints `<n> messages valid` and exits 0, or names the first invalid message and exits 1.
"""
import json
import pathlib
import sys

import jsonschema

schemas = {}
for path in pathlib.Path(sys.argv[1]).glob("*.json"):
    schema = json.loads(path.read_text())
    schemas[schema["title"]] = jsonschema.Draft7Validator(schema)
n = 0
for number, line in enumerate(sys.stdin, 1):
    name, _, text = line.rstrip("\n").partition("\t")
    if name not in schemas:
        sys.exit(f"line {number}: no schema {name!r} in {sys.argv[1]}")
    errors = sorted(schemas[name].iter_errors(json.loads(text)), key=str)
    if errors:
        e = errors[0]
        sys.exit(f"line {number}: {name}: {e.message} at {'/'.join(map(str, e.absolute_path))}")
    n += 1
print(f"{n} messages valid")
