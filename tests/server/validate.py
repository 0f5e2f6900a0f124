#!/usr/bin/env python3
"""validate.py - checks bvhoptd responses against the JSON Schemas in schema/.

usage: validate.py SCHEMA_DIR LISTFILE
LISTFILE holds lines "SCHEMA_NAME JSON_FILE" (e.g. "job.schema.json /tmp/x/3.json").
Prints one line per failure and exits 1 if any failed, else prints a count.
Works with python3-jsonschema 4.10 (Debian bookworm, RefResolver) and newer
releases (the `referencing` registry)."""
import glob
import json
import os
import sys
import warnings

import jsonschema

warnings.simplefilter("ignore", DeprecationWarning)


def load_schemas(d):
    by_name, by_id = {}, {}
    for path in sorted(glob.glob(os.path.join(d, "*.schema.json"))):
        with open(path) as f:
            s = json.load(f)
        jsonschema.Draft202012Validator.check_schema(s)
        by_name[os.path.basename(path)] = s
        by_id[s["$id"]] = s
    return by_name, by_id


def make_validator(schema, by_id):
    try:
        from referencing import Registry, Resource
        reg = Registry().with_resources(
            (i, Resource.from_contents(s)) for i, s in by_id.items())
        return jsonschema.Draft202012Validator(schema, registry=reg)
    except ImportError:
        resolver = jsonschema.RefResolver(schema["$id"], schema, store=dict(by_id))
        return jsonschema.Draft202012Validator(schema, resolver=resolver)


def main():
    by_name, by_id = load_schemas(sys.argv[1])
    validators = {}
    bad = n = 0
    with open(sys.argv[2]) as lf:
        for line in lf:
            if not line.strip():
                continue
            name, path = line.split()
            if name not in validators:
                validators[name] = make_validator(by_name[name], by_id)
            try:
                with open(path) as f:
                    doc = json.load(f)
            except ValueError as e:
                print(f"{path}: not JSON ({e}) for {name}")
                bad += 1
                continue
            errs = sorted(validators[name].iter_errors(doc), key=lambda e: list(e.path))
            n += 1
            for e in errs[:3]:
                print(f"{path} vs {name}: {'/'.join(map(str, e.path))}: {e.message[:300]}")
            bad += bool(errs)
    print(f"{n} documents checked, {bad} invalid")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
