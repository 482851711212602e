#!/usr/bin/python3
"""An independent writer of a gyro frame format fogrig has no code for.

It knows the format only from the layout written below (the same one the C++ test gives fogrig
as a TOML description), packs each frame with struct, and computes the CRC with its own
bit-by-bit code (no zlib, no binascii). It writes the byte stream, and a truth file with what it
meant to send for every frame that leaves it intact, so the test can check what fogrig decoded.

Layout (28 bytes): 55 AA 10 | seq u16 big-endian (wraps 9999 -> 0) | x i32 LE, udeg/s |
y i16 LE, 0.01 deg/s | z f32 LE, angle increment in urad per sample | temperature u8, degC + 40 |
reserved | status u8 (bits 0..2: x/y/z good, bit 4: alarm) | time u32 LE, 100 us ticks |
4 reserved | CRC-16/CCITT-FALSE of bytes 3..25, big-endian.
"""
import argparse
import math
import struct


def crc16_ccitt_false(data: bytes) -> int:
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def frame(seq, x_dps, y_dps, z_dps, temp_c, good, alarm, ticks, rate_hz):
    x = round(x_dps * 1e6)
    y = round(y_dps * 100)
    z_urad = z_dps * math.pi / 180.0 / rate_hz * 1e6
    status = (good[0] << 0) | (good[1] << 1) | (good[2] << 2) | (alarm << 4)
    body = struct.pack(">H", seq) + struct.pack("<ihf", x, y, z_urad)
    body += struct.pack("<BBB", round(temp_c + 40), 0, status)
    body += struct.pack("<I", ticks & 0xFFFFFFFF) + bytes(4)
    f = b"\x55\xAA\x10" + body
    return f + struct.pack(">H", crc16_ccitt_false(f[3:26])), x / 1e6, y / 100, struct.unpack("<f", struct.pack("<f", z_urad))[0]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, required=True)
    ap.add_argument("--rate", type=float, required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--truth", required=True)
    a = ap.parse_args()
    stream = bytearray()
    with open(a.truth, "w") as truth:
        truth.write("seq,x,y,z_urad,temp,valid,time_s\n")
        for i in range(a.frames):
            seq = (9990 + i) % 10000            # crosses the wrap 9999 -> 0
            x = 100.0 * math.sin(i / 50.0)
            y = -12.34 + 0.01 * (i % 300)
            z = 45.0 + 0.001 * i
            temp = 20 + (i % 30)
            good = (1, 1, 0 if i % 97 == 5 else 1)
            alarm = 1 if i % 211 == 7 else 0
            ticks = 4294960000 + i * 25         # 100 us ticks at 400 Hz; wraps at 2^32
            f, xq, yq, zq = frame(seq, x, y, z, temp, good, alarm, ticks, a.rate)
            if i % 150 == 149:
                continue                        # a frame the device never delivered
            if i % 120 == 60:
                stream += b"\x55\x00\x55\xAA"      # line noise before the frame
            if i == 333:
                bad = bytearray(f)
                bad[9] ^= 0x20                  # flipped bit: fails its CRC
                stream += bad
                continue
            stream += f
            valid = int(all(good) and not alarm)
            truth.write(f"{seq},{xq!r},{yq!r},{zq!r},{temp},{valid},{ticks * 1e-4!r}\n")
    with open(a.out, "wb") as out:
        out.write(stream)


if __name__ == "__main__":
    main()
