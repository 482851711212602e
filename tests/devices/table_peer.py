#!/usr/bin/python3
"""An independent Modbus TCP peer for a table fogrig has no code for: pymodbus (not libmodbus)
serving the "ACME RT-2" map below, written from this layout only (the C++ test gives fogrig the
same layout as a TOML description written in the test).

ACME RT-2, two axes, unit id 5. 32-bit values with every byte reversed (DCBA: the register at the
lower address holds the least significant bytes, each register low byte first).
  holding, axis n at 0x0400 + 0x40 (n - 1):
    +0 MODE u16 (0 idle, 5 speed, 7 move) | +1 SPEED_SET f32 rad/s | +3 ACCEL_SET f32 rad/s^2 |
    +5 POS_SET i32 millidegrees
  input, axis n at 0x0800 + 0x40 (n - 1):
    +0 STATE u16 (bit 1 moving, bit 5 fault) | +1 ACT_SPEED f32 rpm | +3 ACT_POS i32 millidegrees |
    +5 CYCLE u16 | +6 ERR u16 (0 none, 0x21 overspeed trip, 0x40 drive)
  coils, axis n at 8 (n - 1): +0 ENABLE | +1 START | +2 HALT
  discrete inputs, axis n at 8 (n - 1): +0 AT_SPEED | +1 IN_POS

Axis 2 shows: 1.5 rpm, -12.345 deg, moving, fault 0x21, cycle 77, AT_SPEED. Axis 1 is at rest.

Every write is logged to --log, decoded with this layout, one line per register it touched:
    hold axis=2 MODE=5
    hold axis=2 SPEED_SET=0.174533
    coil axis=2 START=1
and "READY port=N" goes to stdout once it listens on 127.0.0.1.
"""
import argparse
import asyncio
import struct
import sys

from pymodbus.datastore import ModbusServerContext, ModbusSlaveContext, ModbusSparseDataBlock
from pymodbus.server.async_io import ModbusTcpServer

AXES = (1, 2)
HOLD = {"MODE": (0, "u16"), "SPEED_SET": (1, "f32"), "ACCEL_SET": (3, "f32"), "POS_SET": (5, "i32")}
INPUT = {"STATE": (0, "u16"), "ACT_SPEED": (1, "f32"), "ACT_POS": (3, "i32"), "CYCLE": (5, "u16"),
         "ERR": (6, "u16")}
COILS = {"ENABLE": 0, "START": 1, "HALT": 2}


def hold_base(n):
    return 0x0400 + 0x40 * (n - 1)


def input_base(n):
    return 0x0800 + 0x40 * (n - 1)


def words(kind, v):
    """DCBA: the value's bytes little-endian, two to a register, high byte of each first on the wire."""
    b = struct.pack("<f", v) if kind == "f32" else struct.pack("<i", v)
    return list(struct.unpack(">HH", b))


def value(kind, regs):
    b = struct.pack(">HH", *regs)
    return struct.unpack("<f", b)[0] if kind == "f32" else struct.unpack("<i", b)[0]


class Peer(ModbusSlaveContext):
    def __init__(self, log, **kw):
        super().__init__(zero_mode=True, **kw)
        self.log = log

    def setValues(self, fc_as_hex, address, values):  # noqa: N802 (pymodbus API)
        super().setValues(fc_as_hex, address, values)
        last = address + len(values) - 1
        if fc_as_hex in (6, 16):
            for n in AXES:
                for name, (off, kind) in sorted(HOLD.items(), key=lambda e: e[1][0]):
                    a = hold_base(n) + off
                    width = 1 if kind == "u16" else 2
                    if a > last or a + width - 1 < address:
                        continue
                    regs = self.getValues(3, a, width)
                    v = regs[0] if kind == "u16" else value(kind, regs)
                    text = "%d" % v if kind != "f32" else "%.6g" % v
                    self.log.write("hold axis=%d %s=%s\n" % (n, name, text))
        elif fc_as_hex in (5, 15):
            for i, bit in enumerate(values):
                a = address + i
                for n in AXES:
                    for name, off in COILS.items():
                        if a == 8 * (n - 1) + off:
                            self.log.write("coil axis=%d %s=%d\n" % (n, name, 1 if bit else 0))
        self.log.flush()  # before the reply: the client may read the log right after


def build(log):
    hold, inp, coils, di = {}, {}, {}, {}
    for n in AXES:
        hold[hold_base(n)] = [0] * 7
        block = [0] * 7
        coils[8 * (n - 1)] = [0, 0, 0]
        di[8 * (n - 1)] = [0, 0]
        if n == 2:
            block[0] = 1 << 1                     # moving
            block[1:3] = words("f32", 1.5)        # rpm
            block[3:5] = words("i32", -12345)     # millidegrees
            block[5] = 77
            block[6] = 0x21
            di[8] = [1, 0]                        # AT_SPEED
        inp[input_base(n)] = block
    return Peer(log, hr=ModbusSparseDataBlock(hold), ir=ModbusSparseDataBlock(inp),
                co=ModbusSparseDataBlock(coils), di=ModbusSparseDataBlock(di))


async def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, default=0)
    ap.add_argument("--log", required=True)
    args = ap.parse_args()
    with open(args.log, "w", encoding="ascii") as log:
        context = ModbusServerContext(slaves={5: build(log)}, single=False)
        server = ModbusTcpServer(context, address=("127.0.0.1", args.port))
        task = asyncio.create_task(server.serve_forever())
        await server.serving
        port = server.server.sockets[0].getsockname()[1]
        print("READY port=%d" % port, flush=True)
        await task


if __name__ == "__main__":
    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        sys.exit(0)
