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
from typing import NamedTuple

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


def vulkan_devices() -> list[VulkanDevice] | None:
    """The machine's Vulkan devices, in the loader's order; None where no loader is
    installed or no instance can be made (then Taichi cannot use Vulkan either)."""
    vk = _loader()
    if vk is None:
        return None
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
        devices = []
        for handle in handles[: count.value]:
            props = _PropertiesHead()
            vk.vkGetPhysicalDeviceProperties(ctypes.c_void_p(handle), ctypes.byref(props))
            name = props.deviceName.decode("utf-8", "replace")
            devices.append(VulkanDevice(name, DEVICE_TYPES.get(props.deviceType, "other")))
        return devices
    finally:
        vk.vkDestroyInstance(instance, None)


def only_software_vulkan() -> VulkanDevice | None:
    """The software device where every Vulkan device of the machine is one (so
    Taichi's Vulkan backend would run on the CPU, slowly); None otherwise."""
    devices = vulkan_devices()
    if not devices or not all(d.software for d in devices):
        return None
    return devices[0]


__all__ = ["VulkanDevice", "only_software_vulkan", "vulkan_devices"]
