"""Which Vulkan devices this machine has: the physical devices the Vulkan loader
lists, by name and type, read through the loader's C interface (``ctypes``).

Taichi's ``arch=ti.gpu`` takes CUDA where it is present and otherwise Vulkan, on
whatever device the loader offers first.  On a machine without a GPU that is often
a software device (Mesa's lavapipe, ``llvmpipe``; Google's SwiftShader), which runs
the simulation many times slower than Taichi's own CPU backend (docs/BENCHMARKS.md,
"A software GPU").  Taichi does not report the device's name or type, so
:func:`vulkan_devices` asks the loader directly: ``vkCreateInstance``,
``vkEnumeratePhysicalDevices``, ``vkGetPhysicalDeviceProperties`` (Vulkan 1.0, whose
``deviceType`` names a CPU device as ``VK_PHYSICAL_DEVICE_TYPE_CPU``).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
from typing import Any, NamedTuple

#: ``VkPhysicalDeviceType``'s names (Vulkan 1.0, section "Devices").
DEVICE_TYPES = {0: "other", 1: "integrated", 2: "discrete", 3: "virtual", 4: "cpu"}
#: Device names of the software implementations, for loaders that report them as
#: another type.
SOFTWARE_NAMES = ("llvmpipe", "lavapipe", "swiftshader")

_VK_SUCCESS = 0
_VK_INCOMPLETE = 5
_INSTANCE_CREATE_INFO = 1  # VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO


class VulkanDevice(NamedTuple):
    """A physical device as the Vulkan loader lists it."""

    name: str
    kind: str  # a value of DEVICE_TYPES

    @property
    def software(self) -> bool:
        """Whether it runs on the CPU (lavapipe, llvmpipe, SwiftShader)."""
        lowered = self.name.lower()
        return self.kind == "cpu" or any(s in lowered for s in SOFTWARE_NAMES)


class _InstanceCreateInfo(ctypes.Structure):
    _fields_ = [
        ("sType", ctypes.c_uint32),
        ("pNext", ctypes.c_void_p),
        ("flags", ctypes.c_uint32),
        ("pApplicationInfo", ctypes.c_void_p),
        ("enabledLayerCount", ctypes.c_uint32),
        ("ppEnabledLayerNames", ctypes.c_void_p),
        ("enabledExtensionCount", ctypes.c_uint32),
        ("ppEnabledExtensionNames", ctypes.c_void_p),
    ]


class _PropertiesHead(ctypes.Structure):
    """The first fields of ``VkPhysicalDeviceProperties`` (the rest, the limits,
    lands in the padding: the structure is about 830 bytes in Vulkan 1.0)."""

    _fields_ = [
        ("apiVersion", ctypes.c_uint32),
        ("driverVersion", ctypes.c_uint32),
        ("vendorID", ctypes.c_uint32),
        ("deviceID", ctypes.c_uint32),
        ("deviceType", ctypes.c_uint32),
        ("deviceName", ctypes.c_char * 256),
        ("rest", ctypes.c_uint8 * 4096),
    ]


def _loader():
    """The Vulkan loader, or None where it is not installed."""
    for name in ("libvulkan.so.1", ctypes.util.find_library("vulkan")):
        if not name:
            continue
        try:
            return ctypes.CDLL(name)
        except OSError:
            continue
    return None


class _MemoryHeap(ctypes.Structure):
    _fields_ = [("size", ctypes.c_uint64), ("flags", ctypes.c_uint32)]


class _MemoryProperties(ctypes.Structure):
    """``VkPhysicalDeviceMemoryProperties`` (Vulkan 1.0)."""

    _fields_ = [
        ("memoryTypeCount", ctypes.c_uint32),
        ("memoryTypes", ctypes.c_uint32 * 64),  # 32 x (propertyFlags, heapIndex)
        ("memoryHeapCount", ctypes.c_uint32),
        ("memoryHeaps", _MemoryHeap * 16),
    ]


_DEVICE_LOCAL = 0x1  # VK_MEMORY_HEAP_DEVICE_LOCAL_BIT


def _with_instance(vk, use):
    """``use(vk, instance, handles)`` on a fresh instance and its physical devices;
    None where no instance can be made or the devices cannot be listed."""
    info = _InstanceCreateInfo(sType=_INSTANCE_CREATE_INFO)
    instance = ctypes.c_void_p()
    if vk.vkCreateInstance(ctypes.byref(info), None, ctypes.byref(instance)) != 0:
        return None
    try:
        count = ctypes.c_uint32(0)
        vk.vkEnumeratePhysicalDevices(instance, ctypes.byref(count), None)
        handles = (ctypes.c_void_p * max(count.value, 1))()
        status = vk.vkEnumeratePhysicalDevices(instance, ctypes.byref(count), handles)
        if status not in (_VK_SUCCESS, _VK_INCOMPLETE):
            return None
        return use(vk, [ctypes.c_void_p(h) for h in handles[: count.value]])
    finally:
        vk.vkDestroyInstance(instance, None)


def _describe(vk, handles) -> list[VulkanDevice]:
    devices = []
    for handle in handles:
        props = _PropertiesHead()
        vk.vkGetPhysicalDeviceProperties(handle, ctypes.byref(props))
        name = props.deviceName.decode("utf-8", "replace")
        devices.append(VulkanDevice(name, DEVICE_TYPES.get(props.deviceType, "other")))
    return devices


def _local_memory(vk, handles) -> int | None:
    if not handles:
        return None
    props = _MemoryProperties()
    vk.vkGetPhysicalDeviceMemoryProperties(handles[0], ctypes.byref(props))
    heaps = props.memoryHeaps[: min(props.memoryHeapCount, 16)]
    local = [h.size for h in heaps if h.flags & _DEVICE_LOCAL]
    return max(local) if local else None


def vulkan_devices() -> list[VulkanDevice] | None:
    """The machine's Vulkan devices, in the loader's order; None where no loader is
    installed or no instance can be made (then Taichi cannot use Vulkan either)."""
    vk = _loader()
    return None if vk is None else _with_instance(vk, _describe)


def vulkan_memory() -> int | None:
    """Bytes of the first Vulkan device's largest device-local memory heap (the
    device Taichi takes by default); None where it cannot be read."""
    vk = _loader()
    return None if vk is None else _with_instance(vk, _local_memory)


def cuda_memory() -> int | None:
    """Bytes of memory of CUDA device 0 (the driver's ``cuDeviceTotalMem``, which
    needs no context); None where no CUDA driver or device answers."""
    try:
        cuda = ctypes.CDLL("libcuda.so.1")
    except OSError:
        return None
    device = ctypes.c_int(0)
    total = ctypes.c_size_t(0)
    if cuda.cuInit(0) != 0 or cuda.cuDeviceGet(ctypes.byref(device), 0) != 0:
        return None
    if cuda.cuDeviceTotalMem_v2(ctypes.byref(total), device) != 0:
        return None
    return int(total.value)


@functools.cache
def device_memory(arch: str) -> int | None:
    """Bytes of memory of the device Taichi runs ``arch`` on (``"cuda"``,
    ``"vulkan"``); None for the CPU, another backend, or where it cannot be read.
    Asked once per process."""
    if arch == "cuda":
        return cuda_memory()
    if arch == "vulkan":
        return vulkan_memory()
    return None


def check_device_memory(scene: Any, arch: str) -> None:
    """Refuse in one line (:class:`~taichi_slider.model.limits.MemoryLimitError`)
    a scene whose engine fields (:func:`~taichi_slider.model.limits.engine_bytes`)
    exceed the memory of the device ``arch`` runs on, before they are allocated;
    the override is the CPU's (``TAICHI_SLIDER_MEMORY_LIMIT=off``)."""
    from ...model import limits

    if os.environ.get(limits.MEMORY_LIMIT_ENV, "").strip().lower() == "off":
        return
    total = device_memory(arch)
    needed = limits.engine_bytes(scene)
    if total is not None and needed > total:
        raise limits.MemoryLimitError(
            f"a run of {limits.describe_size(scene)} needs about {limits.gib(needed)} "
            f"of {arch} device memory, more than the device's {limits.gib(total)}; make "
            f"it smaller (size, realizations), run it on the CPU (arch 'cpu'), or set "
            f"{limits.MEMORY_LIMIT_ENV}=off to try anyway"
        )


def only_software_vulkan() -> VulkanDevice | None:
    """The software device where every Vulkan device of the machine is one (so
    Taichi's Vulkan backend would run on the CPU, slowly); None otherwise."""
    devices = vulkan_devices()
    if not devices or not all(d.software for d in devices):
        return None
    return devices[0]


__all__ = [
    "VulkanDevice",
    "check_device_memory",
    "cuda_memory",
    "device_memory",
    "only_software_vulkan",
    "vulkan_devices",
    "vulkan_memory",
]
