#!/usr/bin/python3
"""Compares the Python client's derived field table with the C++ layout.

    check_python_layout.py LAYOUT.json CLIENT_DIR
LAYOUT.json: {"block.field": [offset, size], "_segment_size": [0, n], "_command_file_size": [0, n]} written by
tests/exchange/exchange_layout_test.cpp from offsetof()/sizeof(). Exit 0 when every field has the
same offset and size on both sides and neither side has a field the other lacks.
"""
import json
import sys

sys.path.insert(0, sys.argv[2])
import hdtorque_client  # noqa: E402

cpp = json.load(open(sys.argv[1]))
py = {k: [v[0], v[1]] for k, v in hdtorque_client.FIELDS.items()}
bad = []
seg = cpp.pop("_segment_size")[1]
if seg != hdtorque_client.SEGMENT_SIZE:
    bad.append("segment size: C++ %d, Python %d" % (seg, hdtorque_client.SEGMENT_SIZE))
cmd = cpp.pop("_command_file_size")[1]
if cmd != hdtorque_client.COMMAND_FILE_SIZE:
    bad.append("command file size: C++ %d, Python %d" % (cmd, hdtorque_client.COMMAND_FILE_SIZE))
for k in sorted(set(cpp) | set(py)):
    if k not in py:
        bad.append("%s: in C++ only" % k)
    elif k not in cpp:
        bad.append("%s: in Python only" % k)
    elif cpp[k] != py[k]:
        bad.append("%s: C++ offset,size %s, Python %s" % (k, cpp[k], py[k]))
for b in bad:
    print("layout mismatch: " + b)
print("%d fields compared, %d mismatches" % (len(cpp), len(bad)))
sys.exit(1 if bad else 0)
