#!/usr/bin/env python3
"""Writes the hostile seed corpus under tests/fuzz/corpus/ (committed; re-run to regenerate).

Each file is one way a reader can be attacked: truncated, binary garbage, NaN/inf, huge numbers
and lines, wrong types, duplicated keys, wrong versions, inconsistent metadata. The valid
fixtures (fixtures/, electrical/channel-maps/, mechanical/rapid_params.scad) are passed to the
fuzzer as further seed directories by scripts/fuzz.sh, not copied here.
"""
import json
import os
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[2]
OUT = ROOT / "tests" / "fuzz" / "corpus"

TRIAL_HEAD = "# rapid-trial: 1\n# trial_kind: sweep\n# motor: M\n# sample_rate_hz: 100\n"
COLS = "time_s,duty,supply_v,current_a,encoder_counts\n"
ROWS = "0,0,9,0,0\n0.01,0.1,9,0.01,1\n0.02,0.2,9,0.02,3\n"

trial = {
    "truncated-mid-row.csv": TRIAL_HEAD + COLS + "0,0,9,0,0\n0.01,0.1,9",
    "truncated-header.csv": "# rapid-tr",
    "binary-garbage.csv": bytes(range(256)) * 4,
    "nan-inf.csv": TRIAL_HEAD + COLS + "0,nan,9,0,0\n0.01,inf,9,0,1\n0.02,0,-inf,0,2\n",
    "huge-numbers.csv": TRIAL_HEAD + COLS + "0,0,1e308,0,0\n1e308,0,9,1e309,99999999999999999999\n",
    "huge-line.csv": TRIAL_HEAD + "# notes: " + "x" * 70000 + "\n" + COLS + ROWS,
    "wrong-types.csv": TRIAL_HEAD + COLS + "zero,0,9,0,0\n0.01,0.1,9,0.01,1.5\n",
    "duplicated-metadata.csv": TRIAL_HEAD + "# motor: N\n# sample_rate_hz: 50\n" + COLS + ROWS,
    "wrong-version.csv": "# rapid-trial: 2\n" + COLS + ROWS,
    "inconsistent-metadata.csv": TRIAL_HEAD + "# disc_bolts: 3\n# disc_nuts: 40\n"
    "# encoder_cpr: -5\n# aborted: yes\n" + COLS + ROWS,
    "time-backwards.csv": TRIAL_HEAD + COLS + "0,0,9,0,0\n0.02,0,9,0,1\n0.01,0,9,0,2\n",
    "duty-beyond-one.csv": TRIAL_HEAD + COLS + "0,1.0000001,9,0,0\n0.01,-7,9,0,1\n",
    "crlf-bom-mixed.csv": b"\xef\xbb\xbf" + (TRIAL_HEAD + COLS).replace("\n", "\r\n").encode()
    + b"0,0,9,0,0\n0.01,0,9,0,1\r\n\r\n\n",
    "quoted-decimal-comma.csv": TRIAL_HEAD + COLS + '"0","0,5","9","0","0"\n',
    "nul-bytes.csv": (TRIAL_HEAD + COLS).encode() + b"0,0\x00,9,0,0\n",
    "extra-columns.csv": TRIAL_HEAD + "time_s,duty,supply_v,current_a,encoder_counts,x\n"
    "0,0,9,0,0,1\n",
}

motor = json.loads((ROOT / "fixtures/motors/maxon-amax22-64.json").read_text())


def motor_with(**changes):
    m = json.loads(json.dumps(motor))
    m.update(changes)
    return json.dumps(m, indent=1)


motor_files = {
    "truncated.json": json.dumps(motor)[:137],
    "binary-garbage.json": bytes(range(255, -1, -1)) * 3,
    "nan-inf.json": motor_with().replace('"value": 3.85', '"value": NaN').replace(
        '"value": 0.361', '"value": Infinity'),
    "huge-numbers.json": motor_with(gear_ratio=1e308, supply_v=1e400),
    "wrong-types.json": motor_with(r_ohm="3.85", k_nm_per_a=[0.361], gear_ratio=None),
    "duplicated-keys.json": '{"schema": "rapid-motor-params", "schema_version": 1, '
    '"schema_version": 1, "model": "a", "model": "b"}',
    "wrong-version.json": motor_with(schema_version=99),
    "wrong-schema.json": motor_with(schema="rapid-rig"),
    "deep-nesting.json": "[" * 5000 + "]" * 5000,
    "huge-string.json": motor_with(model="</script><script>alert(1)</script>" + "m" * 70000),
    "negative-values.json": motor_with(r_ohm={"value": -1, "unit": "ohm"},
                                       je_kgm2={"value": 0, "unit": "kg*m^2"}),
    "wrong-unit.json": motor_with(r_ohm={"value": 3.85, "unit": "kohm"}),
}

rig = json.loads((ROOT / "fixtures/rig/rapid-rig.json").read_text())


def rig_with(**changes):
    r = json.loads(json.dumps(rig))
    r.update(changes)
    return json.dumps(r)


rig_files = {
    "truncated.json": json.dumps(rig)[:60],
    "empty.json": "",
    "nan.json": rig_with().replace("3.37e-05", "NaN"),
    "wrong-types.json": rig_with(jb_kgm2="3.37e-05", provenance=[1, 2]),
    "duplicated-keys.json": json.dumps(rig)[:-1] + ', "jb_kgm2": 1}',
    "wrong-version.json": rig_with(schema_version=0),
    "huge-numbers.json": rig_with(beta_per_s2=1e308, alpha_nm=1.7976931348623157e308),
    "negative.json": rig_with(jb_kgm2=-3.37e-05),
}

params = {
    "truncated.scad": "disc_radius_mm = 26.2",
    "binary-garbage.scad": bytes((i * 37) % 256 for i in range(2048)),
    "nan.scad": "disc_radius_mm = nan; // mm\n",
    "huge-number.scad": "disc_radius_mm = 1e999; // mm\nhole_count = 99999999999999999999; // 1\n",
    "duplicated-name.scad": "a = 1; // mm\na = 2; // mm\n",
    "expression.scad": "disc_radius_mm = 2 * 13; // mm\n",
    "no-unit.scad": "disc_radius_mm = 26.25;\n",
    "huge-line.scad": "// " + "c" * 70000 + "\nx = 1; // mm\n",
}

channel_map_text = (ROOT / "electrical/channel-maps/ni-pci-6221.json").read_text()
cm = json.loads(channel_map_text)


def cm_with(**changes):
    c = json.loads(json.dumps(cm))
    c.update(changes)
    return json.dumps(c)


channel_maps = {
    "truncated.json": channel_map_text[: len(channel_map_text) // 2],
    "wrong-types.json": cm_with(pacing=5, current="channel 0"),
    "wrong-version.json": cm_with(schema_version="1"),
    "unknown-pacing.json": cm_with(pacing="warp"),
    "duplicated-keys.json": channel_map_text.rstrip()[:-1] + ', "pacing": "auto"}',
    "binary-garbage.json": b"{\x00\xff\xfe\"schema\": \x80}",
}


# The USB bench's device-to-host byte stream (daq/usb_protocol.h, electrical/firmware/PROTOCOL.md):
# COBS frames of type | payload | CRC-16/CCITT-FALSE (little-endian), 0x00-delimited. The first
# byte of each corpus file is the fuzz target's read-size selector, not part of the stream.


def crc16(data):
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def cobs(data):
    out, block = bytearray(), bytearray()
    for byte in data:
        if byte == 0:
            out += bytes([len(block) + 1]) + block
            block = bytearray()
        else:
            block.append(byte)
            if len(block) == 254:
                out += bytes([255]) + block
                block = bytearray()
    out += bytes([len(block) + 1]) + block
    return bytes(out)


def frame(packet, corrupt_crc=False):
    crc = crc16(packet) ^ (0x0101 if corrupt_crc else 0)
    return cobs(packet + bytes([crc & 0xFF, crc >> 8])) + b"\x00"


def tick(n):
    return bytes([0x84]) + (7).to_bytes(2, "little") + n.to_bytes(4, "little") + \
        (n * 37).to_bytes(4, "little", signed=True) + bytes(9)


info = bytes([0x81, 1, 1, 0, 1, 0, 1, 0]) + bytes(26)
usb_streams = {
    "ticks.bin": b"\x03" + b"".join(frame(tick(n)) for n in range(8)),
    "info-boot-stopped.bin": b"\x01" + frame(info) + frame(bytes([0x86, 1, 2])) +
    frame(bytes([0x85, 7, 0, 5, 0, 0, 0, 2, 0x10, 0x27])),
    "bad-crc.bin": b"\x05" + frame(tick(1), corrupt_crc=True) + frame(tick(2)),
    "truncated-frame.bin": b"\x02" + frame(tick(1))[:9],
    "overlong-no-delimiter.bin": b"\x10" + bytes(range(1, 256)) * 2 + b"\x00" + frame(tick(3)),
    "wrong-length-valid-crc.bin": b"\x04" + frame(tick(1)[:-3]) + frame(bytes([0x83, 1, 2])),
    "unknown-type-valid-crc.bin": b"\x01" + frame(bytes([0x7f, 1, 2, 3])) + frame(bytes([0x01])),
    "only-delimiters.bin": b"\x00" + b"\x00" * 300,
    "garbage.bin": bytes((i * 131 + 7) % 256 for i in range(4096)),
    "error-replies.bin": b"\x06" + b"".join(frame(bytes([0x83, s, c, 0xff, 0xff]))
                                            for s, c in [(1, 0), (2, 200), (3, 255)]),
}

for folder, files in [("trial_file", trial), ("motor_file", motor_files), ("rig_file", rig_files),
                      ("rig_params", params), ("channel_map", channel_maps),
                      ("usb_protocol", usb_streams)]:
    d = OUT / folder
    d.mkdir(parents=True, exist_ok=True)
    for name, content in files.items():
        data = content if isinstance(content, bytes) else content.encode()
        (d / name).write_bytes(data)
print(sum(len(f) for f in [trial, motor_files, rig_files, params, channel_maps, usb_streams]),
      "files")
