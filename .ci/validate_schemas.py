#!/usr/bin/env python3
"""Validate Scoutflow's data files against their JSON schemas (draft 2020-12).

Each row of SCHEMAS pairs a schema with a glob of files, relative to the repository root; YAML
and JSON files are both read. Needs the `jsonschema` and `pyyaml` packages
(`pip install jsonschema pyyaml`). Exits 1, naming each file and error, when any file fails;
exits 1 too when a glob matches no file (a renamed folder must not pass silently).
"""

import glob
import json
import os
import sys

import jsonschema
import yaml

# (schema, glob of files it must accept). Later issues add rows.
SCHEMAS = [
    ("maps/map.schema.json", "maps/*.yaml"),
    ("maps/map.schema.json", "maps/generalise/*/*.yaml"),
    ("maps/map.schema.json", "maps/fleet/*.yaml"),
    ("policies/policy.schema.json", "policies/search-*.json"),
    ("policies/policy.schema.json", "policies/transit*.json"),
    ("policies/policy.schema.json", "policies/global-*.json"),
    ("policies/policy.schema.json", "tests/policies/search-*.json"),
]

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def load(path):
    with open(path, encoding="utf-8") as f:
        if path.endswith(".json"):
            return json.load(f)
        return yaml.safe_load(f)


def validate_dataflow_graphs():
    """The dataflow graphs (`dataflow.yaml`, `dataflow-fleet.yaml` and the good graphs in `tests/graphs/`, not those in
    `broken/`) against `crates/graph/dataflow.schema.json`, as the rows of SCHEMAS are checked.
    Returns (failures, files checked)."""
    schema_path = "crates/graph/dataflow.schema.json"
    schema = load(os.path.join(ROOT, schema_path))
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    failures = 0
    checked = 0
    for pattern in ("dataflow.yaml", "dataflow-fleet.yaml", "tests/graphs/*.yaml"):
        files = sorted(glob.glob(os.path.join(ROOT, pattern)))
        if not files:
            print(f"{pattern}: no file matches (schema {schema_path})", file=sys.stderr)
            failures += 1
        for path in files:
            rel = os.path.relpath(path, ROOT)
            try:
                doc = load(path)
            except yaml.YAMLError as e:
                print(f"{rel}: not readable: {e}", file=sys.stderr)
                failures += 1
                continue
            errors = sorted(validator.iter_errors(doc), key=lambda e: list(e.absolute_path))
            for e in errors:
                where = "/".join(str(p) for p in e.absolute_path) or "(top)"
                print(f"{rel}: {where}: {e.message} (schema {schema_path})", file=sys.stderr)
            failures += len(errors)
            checked += 1
    return failures, checked


def main():
    failures = 0
    checked = 0
    for schema_path, pattern in SCHEMAS:
        schema = load(os.path.join(ROOT, schema_path))
        jsonschema.Draft202012Validator.check_schema(schema)
        validator = jsonschema.Draft202012Validator(schema)
        files = sorted(glob.glob(os.path.join(ROOT, pattern)))
        if not files:
            print(f"{pattern}: no file matches (schema {schema_path})", file=sys.stderr)
            failures += 1
        for path in files:
            rel = os.path.relpath(path, ROOT)
            try:
                doc = load(path)
            except (yaml.YAMLError, json.JSONDecodeError) as e:
                print(f"{rel}: not readable: {e}", file=sys.stderr)
                failures += 1
                continue
            errors = sorted(validator.iter_errors(doc), key=lambda e: list(e.absolute_path))
            for e in errors:
                where = "/".join(str(p) for p in e.absolute_path) or "(top)"
                print(f"{rel}: {where}: {e.message} (schema {schema_path})", file=sys.stderr)
            failures += len(errors)
            checked += 1
    graph_failures, graph_checked = validate_dataflow_graphs()
    failures += graph_failures
    checked += graph_checked
    if failures:
        print(f"{failures} schema error(s)", file=sys.stderr)
        return 1
    print(f"schemas: {checked} file(s) valid")
    return 0


if __name__ == "__main__":
    sys.exit(main())
