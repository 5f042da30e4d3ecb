#!/usr/bin/env python3
# Writes a copy of a grid model whose bottleneck weights and bias are multiplied by S, so its
# features g_t are the original's times S (the bottleneck is linear). A screening tool of
# issue 27 item 5 (docs/RESULTS.md, "Grid features beside the recipe"); the copy keeps the
# source's metadata (settings, seed, steps), so a run's config.json names the source network.
# Usage: python3 scripts/grid_scale_model.py IN.safetensors OUT.safetensors S
import json, struct, sys
from array import array
src, dst, s = sys.argv[1], sys.argv[2], float(sys.argv[3])
raw = open(src, 'rb').read()
n = struct.unpack('<Q', raw[:8])[0]
header = json.loads(raw[8:8+n])
data = bytearray(raw[8+n:])
for name in ('bottleneck.w', 'bottleneck.b'):
    info = header[name]
    assert info['dtype'] == 'F32', info
    a, b = info['data_offsets']
    vals = array('f'); vals.frombytes(bytes(data[a:b]))
    assert sys.byteorder == 'little'
    for i in range(len(vals)): vals[i] *= s
    data[a:b] = vals.tobytes()

# Recompute the contents' checksum (explorer_nn::tensors::TensorMap::checksum: crc32c over
# each tensor's name, shape as u64 LE and f32 LE data, in name order) and write it in place.
T = [0] * 256
for i in range(256):
    c = i
    for _ in range(8):
        c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
    T[i] = c
def crc32c(crc, b):
    crc ^= 0xFFFFFFFF
    for x in b:
        crc = T[(crc ^ x) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF
crc = 0
for name in sorted(k for k in header if k != '__metadata__'):
    info = header[name]
    crc = crc32c(crc, name.encode())
    for d in info['shape']:
        crc = crc32c(crc, struct.pack('<Q', d))
    a, b = info['data_offsets']
    crc = crc32c(crc, bytes(data[a:b]))
hjson = raw[8:8+n].decode()
old = header['__metadata__']['crc32c']
new = format(crc, '08x')
assert hjson.count(old) == 1
out = raw[:8] + hjson.replace(old, new).encode() + bytes(data)
open(dst, 'wb').write(out)
print('scaled', src, '->', dst, 'by', s, '; checksum', old, '->', new)
