"""Lockstep over UDP survives lost datagrams, both ways (PX4's most reported SITL bug is that it does not)."""

import select
import socket
import threading
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.process.profiles import load_profile
from sitl.server import RESEND_S, PlantServer


def test_sitl_resends_a_frame_whose_reply_was_lost_and_carries_on():
    fc_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fc_sock.bind(("127.0.0.1", 0))
    server = PlantServer(fc_sock.getsockname(), load_profile("ideal"), lockstep=True, log=lambda _: None)
    thread = threading.Thread(target=server.run, kwargs={"duration": 0.02})  # 5 frames at 250 Hz
    thread.start()
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.robust_parsing = True
    seen: dict[int, int] = {}
    dropped = 0
    start = time.monotonic()
    try:
        while thread.is_alive() and time.monotonic() - start < 10:
            if not select.select([fc_sock], [], [], 0.2)[0]:
                continue
            data, addr = fc_sock.recvfrom(65535)
            for msg in mav.parse_buffer(data) or []:
                if msg.get_type() != "HIL_SENSOR":
                    continue
                seen[msg.time_usec] = seen.get(msg.time_usec, 0) + 1
                if msg.time_usec == 8000 and dropped < 2:  # lose the replies to frame 2, twice
                    dropped += 1
                    continue
                reply = mavlink.MAVLink_hil_actuator_controls_message(msg.time_usec, [0.0] * 16, 0, 1)
                fc_sock.sendto(reply.pack(mav), addr)
    finally:
        server.stop = True
        thread.join(timeout=5)
        fc_sock.close()
    assert seen[8000] == 3  # sent once, resent twice
    assert all(n == 1 for t, n in seen.items() if t != 8000)
    assert server.frame == 5  # and it finished the flight
    assert time.monotonic() - start >= 2 * RESEND_S


def test_fc_answers_a_repeated_frame_with_its_previous_reply_without_ticking_again():
    from fc.process.app import FcOptions, FlightControllerProcess

    proc = FlightControllerProcess(FcOptions(lockstep=True, sim=False, udp=("127.0.0.1", 9)), log=lambda _: None)
    sitl = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sitl.bind(("127.0.0.1", 0))
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=51)
    thread = threading.Thread(target=proc._run_lockstep)
    proc.options.duration = 0.02
    thread.start()
    try:

        def frame(usec):
            return mavlink.MAVLink_hil_sensor_message(
                usec, 0, 0, -9.81, 0, 0, 0, 0.21, 0, 0.42, 1013.0, 0, 100, 20, 0x1FFF, 0
            ).pack(mav)

        replies = []
        for usec in (0, 4000, 4000, 8000, 12000, 16000, 20000):
            sitl.sendto(frame(usec), ("127.0.0.1", proc.plant.port))
            if select.select([sitl], [], [], 2)[0]:
                data, _ = sitl.recvfrom(65535)
                replies += [m.time_usec for m in mav.parse_buffer(data) or []]
        assert replies[:4] == [0, 4000, 4000, 8000]
        assert proc.autopilot.health.ticks == 6  # 0, 4, 8, 12, 16, 20 ms: the repeat did not tick
    finally:
        proc.stop = True
        thread.join(timeout=5)
        proc.close()
        sitl.close()
    assert np.all(proc.autopilot.command == 0)  # disarmed all along


def test_a_ground_station_that_went_away_is_forgotten_and_does_not_drown_the_others(monkeypatch):
    import fc.process.link as link

    monkeypatch.setattr(link, "PEER_TIMEOUT_S", 0.2)
    fc_end = link.UdpLink(("127.0.0.1", 0))
    gone = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gone.bind(("127.0.0.1", 0))
    live = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    live.bind(("127.0.0.1", 0))
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    gone.sendto(hb.pack(mav), ("127.0.0.1", fc_end.port))
    time.sleep(0.05)
    assert fc_end.receive() and gone.getsockname() in fc_end.peers
    gone.close()  # the first ground station exits
    for _ in range(50):  # fc keeps sending: every datagram to the closed port comes back as an ICMP error
        fc_end.send(hb)
    live.sendto(hb.pack(mav), ("127.0.0.1", fc_end.port))
    time.sleep(0.05)
    got = fc_end.receive(max_datagrams=4)
    assert [addr for _, addr in got] == [live.getsockname()]  # the live one is heard despite the errors
    time.sleep(0.3)
    live.sendto(hb.pack(mav), ("127.0.0.1", fc_end.port))
    time.sleep(0.05)
    fc_end.receive()
    assert fc_end.peers == [live.getsockname()]  # the silent one is forgotten
    fc_end.close()
    live.close()
