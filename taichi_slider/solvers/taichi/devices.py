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


#: ``VkPhysicalDeviceLimits`` (Vulkan 1.0) as far as the compute limits: 11
#: ``uint32_t``, 2 ``VkDeviceSize``, 38 ``uint32_t`` (the descriptor, vertex,
#: tessellation, geometry and fragment limits), then ``maxComputeSharedMemorySize``
#: and the work-group limits.
_LIMIT_FIELDS: list[tuple[str, Any]] = (
    [(f"_image_{i}", ctypes.c_uint32) for i in range(11)]
    + [("bufferImageGranularity", ctypes.c_uint64)]
    + [("sparseAddressSpaceSize", ctypes.c_uint64)]
    + [(f"_stage_{i}", ctypes.c_uint32) for i in range(38)]
    + [
        ("maxComputeSharedMemorySize", ctypes.c_uint32),
        ("maxComputeWorkGroupCount", ctypes.c_uint32 * 3),
        ("maxComputeWorkGroupInvocations", ctypes.c_uint32),
        ("maxComputeWorkGroupSize", ctypes.c_uint32 * 3),
    ]
)


class _LimitsHead(ctypes.Structure):
    """The first fields of ``VkPhysicalDeviceLimits`` (:data:`_LIMIT_FIELDS`)."""

    _fields_ = _LIMIT_FIELDS


class _PropertiesHead(ctypes.Structure):
    """The first fields of ``VkPhysicalDeviceProperties`` and of its limits (the
    rest lands in the padding: the structure is about 830 bytes in Vulkan 1.0)."""

    _fields_ = [
        ("apiVersion", ctypes.c_uint32),
        ("driverVersion", ctypes.c_uint32),
        ("vendorID", ctypes.c_uint32),
        ("deviceID", ctypes.c_uint32),
        ("deviceType", ctypes.c_uint32),
        ("deviceName", ctypes.c_char * 256),
        ("pipelineCacheUUID", ctypes.c_uint8 * 16),
        ("limits", _LimitsHead),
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


def _shared_memory(vk, handles) -> int | None:
    if not handles:
        return None
    props = _PropertiesHead()
    vk.vkGetPhysicalDeviceProperties(handles[0], ctypes.byref(props))
    return int(props.limits.maxComputeSharedMemorySize) or None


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


def vulkan_shared_memory() -> int | None:
    """Bytes of on-chip memory a work group of the first Vulkan device may share
    (``maxComputeSharedMemorySize``: 32 KiB on lavapipe, 48 KiB on NVIDIA's
    drivers); None where it cannot be read."""
    vk = _loader()
    return None if vk is None else _with_instance(vk, _shared_memory)


def _cuda():
    """The CUDA driver with device 0 initialised, and that device; None where no
    CUDA driver or device answers."""
    try:
        cuda = ctypes.CDLL("libcuda.so.1")
    except OSError:
        return None
    device = ctypes.c_int(0)
    if cuda.cuInit(0) != 0 or cuda.cuDeviceGet(ctypes.byref(device), 0) != 0:
        return None
    return cuda, device


#: ``CU_DEVICE_ATTRIBUTE_MAX_SHARED_MEMORY_PER_BLOCK``: the static shared memory a
#: thread block may have (48 KiB on every CUDA device since Fermi); Taichi's shared
#: arrays are static ones.
_CUDA_SHARED_PER_BLOCK = 8


def cuda_shared_memory() -> int | None:
    """Bytes of static shared memory a thread block of CUDA device 0 may have;
    None where no CUDA driver or device answers."""
    found = _cuda()
    if found is None:
        return None
    cuda, device = found
    value = ctypes.c_int(0)
    if cuda.cuDeviceGetAttribute(ctypes.byref(value), _CUDA_SHARED_PER_BLOCK, device):
        return None
    return int(value.value) or None


def cuda_memory() -> int | None:
    """Bytes of memory of CUDA device 0 (the driver's ``cuDeviceTotalMem``, which
    needs no context); None where no CUDA driver or device answers."""
    found = _cuda()
    if found is None:
        return None
    cuda, device = found
    total = ctypes.c_size_t(0)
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


#: Bytes of shared memory a work group may use where the device does not say:
#: the least that Vulkan 1.0 guarantees (``maxComputeSharedMemorySize``).
GUARANTEED_SHARED = 16 * 1024


@functools.cache
def shared_memory(arch: str) -> int:
    """Bytes of on-chip memory one work group (thread block) of the device Taichi
    runs ``arch`` on may share: the device's own limit (CUDA: the static shared
    memory per block; Vulkan: ``maxComputeSharedMemorySize``), or
    :data:`GUARANTEED_SHARED` where it cannot be read.  Asked once per process."""
    found = None
    if arch == "cuda":
        found = cuda_shared_memory()
    elif arch == "vulkan":
        found = vulkan_shared_memory()
    return found or GUARANTEED_SHARED


def check_device_memory(scene: Any, arch: str, extra: int = 0) -> None:
    """Refuse in one line (:class:`~taichi_slider.model.limits.MemoryLimitError`)
    a scene whose engine fields (:func:`~taichi_slider.model.limits.engine_bytes`)
    and ``extra`` bytes (a stepping strategy's own fields) exceed the memory of the
    device ``arch`` runs on, before they are allocated; the override is the CPU's
    (``TAICHI_SLIDER_MEMORY_LIMIT=off``)."""
    from ...model import limits

    if os.environ.get(limits.MEMORY_LIMIT_ENV, "").strip().lower() == "off":
        return
    total = device_memory(arch)
    needed = limits.engine_bytes(scene) + extra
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
    "cuda_shared_memory",
    "device_memory",
    "only_software_vulkan",
    "shared_memory",
    "vulkan_devices",
    "vulkan_memory",
    "vulkan_shared_memory",
]
