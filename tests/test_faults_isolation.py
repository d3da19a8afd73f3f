"""Fault matrix 7: isolation. With default settings (discovery range LOCALHOST, as `mm run`
sets it) no DDS packet leaves loopback.

Two checks on one short lockstep run:

1. /proc (always): every socket of every node process, matched by inode from /proc/<pid>/fd to
   /proc/net/{udp,udp6,tcp,tcp6}. No TCP socket; no UDP socket connected to a non-loopback peer; the
   sockets on the run's DDS ports (7400 + 250 domain .. + 249) bound to loopback or the wildcard. This
   alone does not prove that nothing is sent: Fast DDS 2.14 also opens one unconnected sender socket
   per network interface, bound to that interface's address (seen here: 192.0.2.2 on eth0) — the
   LOCALHOST range empties the peer list rather than setting an interface whitelist.
2. tcpdump (when it is installed and we may capture; CI's image has no tcpdump, so this part is
   skipped there): every non-loopback interface that is up is captured for the whole run, filtered on
   the run's DDS port range; not one packet may be seen.
"""

from __future__ import annotations

import ipaddress
import os
import shutil
import signal
import socket
import subprocess
import threading
from pathlib import Path

import pytest

from mm_bringup.orchestration.processes import run_processes
from mm_bringup.orchestration.run import RunResult, execute
from mm_bringup.orchestration.run_config import RunOptions, prepare

NODES = {"bridge", "trajectory_generator", "platform_controller", "arm_controller", "recorder"}


def _hex_addr(text: str) -> tuple[str, int]:
    """An address of /proc/net/{udp,tcp}[6] ("0100007F:1F90") as (ip, port)."""
    ip_hex, port_hex = text.split(":")
    raw = bytes.fromhex(ip_hex)
    if len(raw) == 4:
        ip = socket.inet_ntop(socket.AF_INET, raw[::-1])
    else:  # four little-endian 32-bit words
        ip = socket.inet_ntop(socket.AF_INET6, b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4)))
    return ip, int(port_hex, 16)


def sockets_by_inode() -> dict[int, tuple[str, tuple[str, int], tuple[str, int]]]:
    """{inode: (protocol, local (ip, port), remote (ip, port))} of every IP socket of the machine."""
    out = {}
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        lines = Path(f"/proc/net/{proto}").read_text().splitlines()[1:]
        for line in lines:
            cols = line.split()
            out[int(cols[9])] = (proto, _hex_addr(cols[1]), _hex_addr(cols[2]))
    return out


def socket_inodes(pid: int) -> set[int]:
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    return inodes


def _loopback_or_any(ip: str) -> bool:
    addr = ipaddress.ip_address(ip)
    return addr.is_loopback or addr.is_unspecified or (
        isinstance(addr, ipaddress.IPv6Address) and addr.ipv4_mapped is not None
        and (addr.ipv4_mapped.is_loopback or addr.ipv4_mapped.is_unspecified))


def _interfaces() -> list[str]:
    """Non-loopback network interfaces that are up."""
    names = []
    for path in Path("/sys/class/net").iterdir():
        try:
            up = (path / "operstate").read_text().strip() in ("up", "unknown")
        except OSError:
            continue
        if path.name != "lo" and up:
            names.append(path.name)
    return names


def _run_with_probe(tmp: Path, domain: int, probe) -> RunResult:  # noqa: ANN001 - probe(pids) -> bool: done
    out = tmp / "run"
    done = threading.Event()

    def watch() -> None:
        while not done.wait(0.5):
            pids = run_processes(out / "params.yaml")
            if set(pids) >= NODES and (out / "bag" / "bag_0.mcap").exists() and probe(pids):
                return

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    try:
        return execute(prepare(RunOptions(duration_s=3.0, out=out, domain_id=domain, hardware="ideal",
                                          progress=False, analyse=False)))
    finally:
        done.set()
        thread.join()


def test_no_node_has_a_socket_that_talks_to_a_non_loopback_peer(tmp_path: Path, ros_domain: int) -> None:
    seen: dict[str, list[tuple[str, tuple[str, int], tuple[str, int]]]] = {}
    domain = ros_domain
    first, last = 7400 + 250 * domain, 7400 + 250 * domain + 249

    def probe(pids: dict[str, int]) -> bool:
        """Snapshot every node's sockets; done once each node has its DDS participant up."""
        table = sockets_by_inode()
        snapshot = {name: [table[i] for i in socket_inodes(pid) if i in table] for name, pid in pids.items()}
        if all(any(first <= port <= last for _p, (_ip, port), _r in socks) for socks in snapshot.values()):
            seen.update(snapshot)
            return True
        return False

    _run_with_probe(tmp_path, domain, probe)
    assert set(seen) >= NODES, "the run ended before every node's sockets could be inspected"
    for name, socks in seen.items():
        assert socks, name
        assert not [s for s in socks if s[0].startswith("tcp")], (name, socks)
        for proto, (ip, port), (rip, rport) in socks:
            assert rport == 0 or _loopback_or_any(rip), (name, proto, ip, port, rip, rport)
            if first <= port <= last:
                assert _loopback_or_any(ip), (name, proto, ip, port)
        assert any(first <= port <= last for _p, (_ip, port), _r in socks), (name, socks)  # DDS of this domain


@pytest.mark.skipif(shutil.which("tcpdump") is None or os.geteuid() != 0,
                    reason="needs tcpdump and the right to capture (CI's image has neither)")
def test_no_dds_packet_of_a_run_is_seen_on_any_non_loopback_interface(tmp_path: Path, ros_domain: int) -> None:
    interfaces = _interfaces()
    if not interfaces:
        pytest.skip("no non-loopback interface is up")
    domain = ros_domain
    first, last = 7400 + 250 * domain, 7400 + 250 * domain + 249
    captures = []
    for iface in interfaces:
        captures.append(subprocess.Popen(
            ["tcpdump", "-i", iface, "-nn", "-l", "-p", f"udp portrange {first}-{last}"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    out = tmp_path / "run"
    try:
        result = execute(prepare(RunOptions(duration_s=2.0, out=out, domain_id=domain, hardware="ideal",
                                            progress=False, analyse=False)))
    finally:
        texts = []
        for proc in captures:
            proc.send_signal(signal.SIGINT)
            texts.append(proc.communicate(timeout=20))
    assert set(result.exit_codes.values()) == {0}
    for iface, (stdout, stderr) in zip(interfaces, texts):
        assert f"listening on {iface}" in stderr, stderr  # the capture ran
        assert stdout.strip() == "", f"DDS packets on {iface}:\n{stdout[:2000]}"
        assert "0 packets captured" in stderr, stderr
