"""A model's process tree (the model process and every process it starts, an external command included): who is
in it, how much memory it holds, how much GPU memory its processes hold, and ending all of it.

Read from /proc (children lists and statm), which costs microseconds per process where walking the whole
process table (psutil's children()) costs milliseconds, so the runner can sample every few tens of ms.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal

_PAGE_MB = os.sysconf("SC_PAGE_SIZE") / (1024.0 * 1024.0)


def descendants(pid: int) -> list[int]:
    """Every live descendant of ``pid`` (children, grandchildren, ...), from /proc/<pid>/task/*/children."""
    found, todo = [], [pid]
    while todo:
        parent = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{parent}/task")
        except OSError:
            continue
        for tid in tasks:
            try:
                with open(f"/proc/{parent}/task/{tid}/children") as handle:
                    kids = [int(k) for k in handle.read().split()]
            except OSError:
                continue
            found.extend(kids)
            todo.extend(kids)
    return found


def rss_mb(pid: int) -> float:
    """Resident memory of one process in MiB (0 when it has gone)."""
    try:
        with open(f"/proc/{pid}/statm") as handle:
            return int(handle.read().split()[1]) * _PAGE_MB
    except (OSError, IndexError, ValueError):
        return 0.0


def tree_rss_mb(pid: int) -> float:
    """Resident memory of ``pid`` and all its descendants (shared pages count once per process: an upper bound)."""
    return sum(rss_mb(p) for p in [pid, *descendants(pid)])


def kill_tree(pid: int) -> None:
    """SIGKILL ``pid``, its process group and every descendant with theirs (a command may sit in its own group)."""
    victims = [pid, *descendants(pid)]
    for victim in victims:
        for kill in (lambda p: os.killpg(os.getpgid(p), signal.SIGKILL), lambda p: os.kill(p, signal.SIGKILL)):
            try:
                kill(victim)
            except (ProcessLookupError, PermissionError):
                pass


class _ProcessInfo(ctypes.Structure):  # nvmlProcessInfo_v2_t of nvml.h
    _fields_ = [("pid", ctypes.c_uint), ("usedGpuMemory", ctypes.c_ulonglong),
                ("gpuInstanceId", ctypes.c_uint), ("computeInstanceId", ctypes.c_uint)]


_NOT_AVAILABLE = ctypes.c_ulonglong(-1).value  # NVML_VALUE_NOT_AVAILABLE


class GpuMemoryProbe:
    """GPU memory per process through NVML (libnvidia-ml, which ships with the NVIDIA driver).

    Called through ctypes with the four functions needed: nvidia-ml-py, its Python binding, is not among the
    wheels this project installs from. ``open()`` is None where no NVIDIA driver or GPU is visible, so the
    caller records NULL rather than 0.
    """

    def __init__(self, lib: ctypes.CDLL, devices: list[ctypes.c_void_p]) -> None:
        self._lib, self._devices = lib, devices

    @classmethod
    def open(cls) -> "GpuMemoryProbe | None":
        name = ctypes.util.find_library("nvidia-ml") or "libnvidia-ml.so.1"
        try:
            lib = ctypes.CDLL(name)
            if lib.nvmlInit_v2() != 0:
                return None
            count = ctypes.c_uint(0)
            if lib.nvmlDeviceGetCount_v2(ctypes.byref(count)) != 0 or count.value == 0:
                return None
            devices = []
            for index in range(count.value):
                handle = ctypes.c_void_p()
                if lib.nvmlDeviceGetHandleByIndex_v2(index, ctypes.byref(handle)) == 0:
                    devices.append(handle)
            getattr(lib, "nvmlDeviceGetComputeRunningProcesses_v2")
        except (OSError, AttributeError):
            return None
        return cls(lib, devices) if devices else None

    def used_mb(self, pids: set[int]) -> float:
        """GPU memory held by ``pids`` on every visible device, in MiB."""
        total = 0
        for device in self._devices:
            count = ctypes.c_uint(64)
            infos = (_ProcessInfo * count.value)()
            if self._lib.nvmlDeviceGetComputeRunningProcesses_v2(device, ctypes.byref(count), infos) != 0:
                continue
            total += sum(infos[i].usedGpuMemory for i in range(count.value)
                         if infos[i].pid in pids and infos[i].usedGpuMemory != _NOT_AVAILABLE)
        return total / (1024.0 * 1024.0)


class TreeSampler:
    """Peak resident memory of a process tree and peak GPU memory of its processes, sampled on demand."""

    def __init__(self, pid: int, gpu: GpuMemoryProbe | None) -> None:
        self.pid, self._gpu = pid, gpu
        self.reset()

    def reset(self) -> None:
        self.peak_rss_mb = 0.0
        self.peak_gpu_mb: float | None = None if self._gpu is None else 0.0

    def sample(self) -> float:
        """Take one reading; return the tree's resident memory now (MiB)."""
        pids = [self.pid, *descendants(self.pid)]
        now = sum(rss_mb(p) for p in pids)
        self.peak_rss_mb = max(self.peak_rss_mb, now)
        if self._gpu is not None:
            self.peak_gpu_mb = max(self.peak_gpu_mb or 0.0, self._gpu.used_mb(set(pids)))
        return now
