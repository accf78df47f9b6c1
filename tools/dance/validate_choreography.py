#!/usr/bin/python3
"""Validates choreography JSON files against docs/choreography.schema.json (python3-jsonschema).

usage: tools/dance/validate_choreography.py FILE.json...   exit 0 when all are valid, 1 otherwise
Beyond the schema it checks what JSON Schema can't say: phrases in time order, end > start,
every phrase's beats inside [start, end).
"""
import json
import pathlib
import sys

import jsonschema

SCHEMA = pathlib.Path(__file__).resolve().parents[2] / "docs" / "choreography.schema.json"


def check(path, validator):
    doc = json.loads(pathlib.Path(path).read_text())
    errors = [f"{'/'.join(map(str, e.absolute_path)) or '(top)'}: {e.message}" for e in validator.iter_errors(doc)]
    if not errors:
        prev_end = 0.0
        for i, p in enumerate(doc["phrases"]):
            if not p["end"] > p["start"]:
                errors.append(f"phrases/{i}: end {p['end']} <= start {p['start']}")
            if p["start"] < prev_end - 1e-6:
                errors.append(f"phrases/{i}: starts at {p['start']} before the previous phrase ends ({prev_end})")
            if any(b < p["start"] - 1e-6 or b >= p["end"] for b in p["beats"]):
                errors.append(f"phrases/{i}: a beat lies outside [start, end)")
            prev_end = p["end"]
    for e in errors:
        print(f"{path}: {e}", file=sys.stderr)
    return not errors


def main():
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    schema = json.loads(SCHEMA.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    ok = all([check(p, validator) for p in sys.argv[1:]])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
