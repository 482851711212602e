#!/usr/bin/python3
"""An independent Modbus TCP peer for the turntable driver: pymodbus (not libmodbus) serving the
register map v1 of docs/protocols.md section 2, written here from the document, not from the C++ code.

It logs every write it receives, one line per request, to --log:
    fc=16 addr=0x0101 values=0003,0000,0000,4120,0000
and prints "READY port=N" on stdout once it listens on 127.0.0.1 (port 0 = any free port).

The controller behind it is deliberately minimal: REQUEST_REMOTE grants remote (SYS_STATUS bit 0),
ENABLE sets ENABLED; GO and everything else are only stored. Factory limits are 500 deg/s and
1000 deg/s^2 on every axis. Addresses outside the map answer exception 02 (sparse data blocks).
"""
import argparse
import asyncio
import struct
import sys

from pymodbus.datastore import ModbusServerContext, ModbusSlaveContext, ModbusSparseDataBlock
from pymodbus.server.async_io import ModbusTcpServer

AXES = (1, 2, 3)
HOLD_GLOBAL = 3       # SYS_CONTROL, WATCHDOG_MS, HEARTBEAT
HOLD_AXIS = 0x1E      # AXIS_CONTROL .. SETTLE_MS
INPUT_GLOBAL = 8      # SYS_STATUS .. SAMPLE_COUNTER (u32)
INPUT_AXIS = 0x1A     # STATUS .. FACTORY_ACCEL_MAX


def f32_words(v):
    hi, lo = struct.unpack(">HH", struct.pack(">f", v))
    return [hi, lo]


class Peer(ModbusSlaveContext):
    def __init__(self, log, **kw):
        super().__init__(zero_mode=True, **kw)  # 0-based PDU addresses, as in docs/protocols.md
        self.log = log

    def setValues(self, fc_as_hex, address, values):  # noqa: N802 (pymodbus API)
        if fc_as_hex in (6, 16):
            words = ",".join("%04X" % v for v in values)
            self.log.write("fc=%d addr=0x%04X values=%s\n" % (fc_as_hex, address, words))
            self.log.flush()  # before the reply goes out: the client may read the log right after
        super().setValues(fc_as_hex, address, values)
        if fc_as_hex not in (6, 16):
            return
        for i, v in enumerate(values):
            self.react(address + i, v)

    def react(self, addr, value):
        if addr == 0x0000:  # SYS_CONTROL bit 0 request remote -> SYS_STATUS bit 0 remote granted
            status = self.getValues(4, 0x0000, 1)[0]
            status = (status | 1) if value & 1 else (status & ~1)
            super().setValues(4, 0x0000, [status])
        for n in AXES:
            if addr == 0x0100 * n:  # AXIS_CONTROL bit 0 ENABLE -> STATUS bit 0 ENABLED
                status = self.getValues(4, 0x0100 * n, 1)[0]
                status = (status | 1) if value & 1 else (status & ~1)
                super().setValues(4, 0x0100 * n, [status])


def build(log):
    hold = {0x0000: [0] * HOLD_GLOBAL}
    inp = {0x0000: [0x0008 | 0x0040, 0x0100, 3, 0, 0, 0, 0, 0]}  # AMP_POWER_OK|SIMULATION, v1.0, 3 axes
    for n in AXES:
        hold[0x0100 * n] = [0] * HOLD_AXIS
        block = [0] * INPUT_AXIS
        block[0x16:0x18] = f32_words(500.0)   # FACTORY_RATE_MAX
        block[0x18:0x1A] = f32_words(1000.0)  # FACTORY_ACCEL_MAX
        inp[0x0100 * n] = block
    return Peer(log, hr=ModbusSparseDataBlock(hold), ir=ModbusSparseDataBlock(inp))


async def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, default=0)
    ap.add_argument("--log", required=True)
    args = ap.parse_args()
    with open(args.log, "w", encoding="ascii") as log:
        context = ModbusServerContext(slaves=build(log), single=True)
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
