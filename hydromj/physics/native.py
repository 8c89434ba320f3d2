"""The native engine: the hydraulics callback as a numba ``@cfunc`` that MuJoCo calls without Python.

``mujoco.set_mjcb_control`` accepts a ctypes function pointer and installs it
natively, so a step costs no interpreter round trip and no GIL. The callback
computes exactly what :func:`hydromj.physics.callback.make_python_callback` computes (the
readable reference): it calls :func:`hydromj.physics.hydraulics.step_chamber_pressures`
itself, compiled by numba from the same source, with the same float operations
in the same order (no fastmath, so no reassociation and no FMA contraction).
:func:`self_check` verifies it bit for bit before a plant uses it.

Design
------
* The cfunc is compiled once per process (and cached on disk by numba), so it
  cannot hold per-plant constants. Those live in a process-global table of
  ``NSLOTS`` rows, one per registered ``mjData``, keyed by the ``mjData``
  address that MuJoCo passes to the callback. A row holds the byte offsets of
  ``time``, ``qpos``, ``qvel``, ``ctrl`` and ``userdata`` inside the ``mjData``
  struct, the qpos/dof addresses of the three actuated joints, ``dt``, the valve
  limit and the 3 x 12 actuator parameters of
  :func:`hydromj.physics.hydraulics.actuator_parameters`. An ``mjData`` with no row is
  left untouched.
* The table's address reaches the compiled code by symbol name: the cfunc
  refers to an external global ``TABLE_SYMBOL`` that ``llvmlite.binding.add_symbol``
  binds to the table at import, so the cached machine code stays valid in every
  process (no address is baked into it).
* The struct offsets are found at run time, not hard-coded: the first bytes of a
  live ``mjData`` are scanned for its own ``qpos``/``qvel``/... pointers and for a
  sentinel ``time`` (:func:`struct_offsets`), and checked on a second ``mjData``.
* numba's cache does not see that the cfunc depends on hydraulics.py; a stamp
  (hash of that file) next to the cache invalidates it when the file changes.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import types as pytypes
import weakref
from pathlib import Path

import mujoco
import numpy as np

from . import hydraulics
from . import callback as _plant
from ..layout import Layout

# userdata layout: the callback's (one home: hydromj.physics.callback), as plain ints for the compiled code
UD_SIZE, UD_LAST, UD_VALVE0, UD_SPOOL0 = _plant.UD_SIZE, _plant.UD_LAST_TIME, _plant.UD_VALVE.start, _plant.UD_SPOOL.start
UD_HEAD0, UD_ROD0 = _plant.UD_HEAD.start, _plant.UD_ROD.start
UD_FROM0, UD_SINCE, UD_RAMP0 = _plant.UD_VALVE_FROM.start, _plant.UD_VALVE_SINCE, _plant.UD_RAMP.start
UD_PREV0, UD_SQ0, UD_STEPS, UD_CFROM = (_plant.UD_FORCE_PREV.start, _plant.UD_CHATTER_SQ.start,
                                        _plant.UD_CHATTER_STEPS, _plant.UD_CHATTER_FROM)
NSLOTS = 64
ROW = 64  # 8-byte words per table row
NPARAM = 12
#: A row of the table: the mjData's address (the key), byte offsets of its fields, the actuated joints'
#: addresses, the step, valve limit and spool gain, the valves' null offsets, then 3 x NPARAM actuator
#: parameters.
ROW_LAYOUT = Layout("NativeRow", [("key", 1), ("time", 1), ("qpos", 1), ("qvel", 1), ("ctrl", 1), ("userdata", 1),
                                  ("qadr", 3), ("vadr", 3), ("dt", 1), ("limit", 1), ("spool_gain", 1),
                                  ("spare", 1), ("null_offset", 3), ("params", 3 * NPARAM)])
_W = ROW_LAYOUT.at
W_KEY, W_TIME, W_QPOS, W_QVEL, W_CTRL, W_USERDATA = _W.key, _W.time, _W.qpos, _W.qvel, _W.ctrl, _W.userdata
W_QADR, W_VADR, W_DT, W_LIMIT, W_SPOOL, W_PARAMS = _W.qadr, _W.vadr, _W.dt, _W.limit, _W.spool_gain, _W.params
W_OFFSET = _W.null_offset
assert ROW_LAYOUT.size <= ROW
TABLE_SYMBOL = "hydromj_native_table_v1"

#: Rows of (int64 words); floats are stored through a float64 view of the same buffer.
_TABLE = np.zeros(NSLOTS * ROW, dtype=np.int64)
_TABLE_F = _TABLE.view(np.float64)

try:
    import llvmlite.binding as _ll
    import numba
    from llvmlite import ir as _ir
    from numba import types as _nt
    from numba.core.extending import intrinsic as _intrinsic

    IMPORT_ERROR = ""
except Exception as exc:  # numba missing or broken: the python engine is used
    numba = None
    IMPORT_ERROR = f"{type(exc).__name__}: {exc}"


class NativeUnavailable(RuntimeError):
    """The native engine cannot be used here (the message says why)."""


# --------------------------------------------------------------------------- compiled code

if numba is not None:
    _ll.add_symbol(TABLE_SYMBOL, _TABLE.ctypes.data)

    @_intrinsic
    def _table_address(typingctx):
        def codegen(context, builder, signature, args):
            module = builder.module
            gv = module.globals.get(TABLE_SYMBOL)
            if gv is None:
                gv = _ir.GlobalVariable(module, _ir.IntType(8), name=TABLE_SYMBOL)
                gv.linkage = "external"
            return builder.ptrtoint(gv, _ir.IntType(64))

        return _nt.int64(), codegen

    @_intrinsic
    def _address(typingctx, ptr):
        def codegen(context, builder, signature, args):
            return builder.ptrtoint(args[0], _ir.IntType(64))

        return _nt.int64(ptr), codegen

    @_intrinsic
    def _load_i64(typingctx, addr):
        def codegen(context, builder, signature, args):
            return builder.load(builder.inttoptr(args[0], _ir.IntType(64).as_pointer()))

        return _nt.int64(_nt.int64), codegen

    @_intrinsic
    def _load_f64(typingctx, addr):
        def codegen(context, builder, signature, args):
            return builder.load(builder.inttoptr(args[0], _ir.DoubleType().as_pointer()))

        return _nt.float64(_nt.int64), codegen

    @_intrinsic
    def _store_f64(typingctx, addr, value):
        def codegen(context, builder, signature, args):
            builder.store(args[1], builder.inttoptr(args[0], _ir.DoubleType().as_pointer()))
            return context.get_dummy_value()

        return _nt.void(_nt.int64, _nt.float64), codegen

    def _jit_hydraulics():
        """njit copies of the scalar hydraulics functions, calling each other (same source, same ops)."""
        namespace = dict(vars(hydraulics))
        for name in ("orifice_root", "orifice_root_slope", "valve_flows", "chamber_rates",
                     "step_chamber_pressures", "valve_opening", "held_command", "v_head_at", "v_rod_at"):
            f = getattr(hydraulics, name)
            g = pytypes.FunctionType(f.__code__, namespace, f.__name__, f.__defaults__, f.__closure__)
            g.__qualname__, g.__module__ = f.__qualname__, f.__module__
            namespace[name] = numba.njit(cache=True, error_model="numpy", fastmath=False)(g)
        return namespace["step_chamber_pressures"], namespace["valve_opening"], namespace["held_command"]

    _step_chamber_pressures, _valve_opening, _held_command = _jit_hydraulics()

    def _control(m, d):
        """mjcb_control: the reference callback's operations, reading this mjData's table row."""
        key = _address(d)
        base = _table_address()
        row = -1
        for s in range(NSLOTS):
            if _load_i64(base + 8 * (s * ROW + W_KEY)) == key:
                row = base + 8 * s * ROW
                break
        if row < 0:
            return
        ud = _load_i64(key + _load_i64(row + 8 * W_USERDATA))
        ctrl = _load_i64(key + _load_i64(row + 8 * W_CTRL))
        p = row + 8 * W_PARAMS
        time = _load_f64(key + _load_i64(row + 8 * W_TIME))
        if time > _load_f64(ud + 8 * UD_LAST):
            _store_f64(ud + 8 * UD_LAST, time)
            qpos = _load_i64(key + _load_i64(row + 8 * W_QPOS))
            qvel = _load_i64(key + _load_i64(row + 8 * W_QVEL))
            dt = _load_f64(row + 8 * W_DT)
            limit = _load_f64(row + 8 * W_LIMIT)
            spool_gain = _load_f64(row + 8 * W_SPOOL)
            elapsed = time - _load_f64(ud + 8 * UD_SINCE)
            summed = time > _load_f64(ud + 8 * UD_CFROM)
            for j in range(3):
                held = _held_command(_load_f64(ud + 8 * (UD_FROM0 + j)), _load_f64(ud + 8 * (UD_VALVE0 + j)),
                                     elapsed, _load_f64(ud + 8 * (UD_RAMP0 + j)))
                u = _valve_opening(_load_f64(ud + 8 * (UD_SPOOL0 + j)), held, limit, spool_gain,
                                   _load_f64(row + 8 * (W_OFFSET + j)))
                _store_f64(ud + 8 * (UD_SPOOL0 + j), u)
                x = _load_f64(qpos + 8 * _load_i64(row + 8 * (W_QADR + j)))
                xdot = _load_f64(qvel + 8 * _load_i64(row + 8 * (W_VADR + j)))
                r = p + 8 * NPARAM * j
                p1, p2 = _step_chamber_pressures(
                    x, xdot, _load_f64(ud + 8 * (UD_HEAD0 + j)), _load_f64(ud + 8 * (UD_ROD0 + j)), u, dt,
                    _load_f64(r), _load_f64(r + 8), _load_f64(r + 16), _load_f64(r + 24), _load_f64(r + 32),
                    _load_f64(r + 40), _load_f64(r + 48), _load_f64(r + 56), _load_f64(r + 64),
                    _load_f64(r + 72), _load_f64(r + 80), _load_f64(r + 88))
                _store_f64(ud + 8 * (UD_HEAD0 + j), p1)
                _store_f64(ud + 8 * (UD_ROD0 + j), p2)
                force = _load_f64(r) * p1 - _load_f64(r + 8) * p2
                if summed:
                    change = force - _load_f64(ud + 8 * (UD_PREV0 + j))
                    _store_f64(ud + 8 * (UD_SQ0 + j), _load_f64(ud + 8 * (UD_SQ0 + j)) + change * change)
                _store_f64(ud + 8 * (UD_PREV0 + j), force)
            if summed:
                _store_f64(ud + 8 * UD_STEPS, _load_f64(ud + 8 * UD_STEPS) + 1.0)
        for j in range(3):
            r = p + 8 * NPARAM * j
            _store_f64(ctrl + 8 * j, _load_f64(r) * _load_f64(ud + 8 * (UD_HEAD0 + j))
                       - _load_f64(r + 8) * _load_f64(ud + 8 * (UD_ROD0 + j)))


_CFUNC = None
_LOAD_ERROR = ""


def _hydraulics_stamp() -> str:
    """Hash of the sources the cached callback depends on: the hydraulics and the userdata layout."""
    h = hashlib.sha1()
    for module in (hydraulics, _plant):
        h.update(Path(module.__file__).read_bytes())
    return h.hexdigest()


def load():
    """The compiled callback (a numba CFunc), compiling or loading it from numba's cache on first use."""
    global _CFUNC, _LOAD_ERROR
    if _CFUNC is not None:
        return _CFUNC
    if numba is None:
        raise NativeUnavailable(f"numba is not importable ({IMPORT_ERROR})")
    if _LOAD_ERROR:
        raise NativeUnavailable(_LOAD_ERROR)
    try:
        from numba.core.ccallback import CFunc
        from numba.core.sigutils import normalize_signature

        sig = normalize_signature(_nt.void(_nt.voidptr, _nt.voidptr))
        cf = CFunc(_control, sig, locals={}, options={"error_model": "numpy", "fastmath": False})
        stamp_file = None
        try:
            cf.enable_caching()
            stamp_file = Path(cf._cache.cache_path) / "native._control.hydraulics-stamp"
            stamp = _hydraulics_stamp()
            if not stamp_file.is_file() or stamp_file.read_text() != stamp:
                cf._cache.flush()  # compiled against another hydraulics.py
                cf.compile()
                stamp_file.write_text(stamp)
            else:
                cf.compile()
        except OSError:  # unwritable cache: compile in memory
            cf = CFunc(_control, sig, locals={}, options={"error_model": "numpy", "fastmath": False})
            cf.compile()
        cf.ctypes  # noqa: B018  (materialise the ctypes pointer now)
    except Exception as exc:
        _LOAD_ERROR = f"native callback failed to compile: {type(exc).__name__}: {str(exc).splitlines()[0]}"
        raise NativeUnavailable(_LOAD_ERROR) from exc
    _CFUNC = cf
    return cf


# --------------------------------------------------------------------------- mjData struct offsets

_OFFSETS: dict[str, int] | None = None
_CHUNK = 512  # bytes read at a time; what follows userdata in mjData is far longer


def _scan_offsets(data: mujoco.MjData) -> dict[str, int]:
    targets = {"qpos": data.qpos, "qvel": data.qvel, "ctrl": data.ctrl, "userdata": data.userdata}
    if any(a.size == 0 for a in targets.values()):
        raise NativeUnavailable("the model needs nq, nv, nu and nuserdata > 0 for the offset scan")
    ptrs = {k: a.ctypes.data for k, a in targets.items()}
    addr = data._address
    saved = data.time
    sentinels = (0.7853981633974483e-3 * 12345.6789, 271828.18284590452)
    words = np.empty(0, dtype=np.int64)
    try:
        limit = 1 << 21
        while words.size * 8 < limit:
            chunk = np.frombuffer(ctypes.string_at(addr + words.size * 8, _CHUNK), dtype=np.int64)
            words = np.concatenate([words, chunk])
            if np.any(words == ptrs["userdata"]):
                break
        else:
            raise NativeUnavailable("userdata pointer not found in the first 2 MiB of mjData")
        # a zero-size array (act, plugin_state, ...) and 'buffer' share the pointer of the array that
        # follows them, always earlier in the struct: read a little past the first userdata hit and
        # take each pointer's last occurrence
        end = int(np.flatnonzero(words == ptrs["userdata"])[0]) + 64
        while words.size < end:
            words = np.concatenate([words, np.frombuffer(ctypes.string_at(addr + words.size * 8, _CHUNK),
                                                         dtype=np.int64)])
        words = words[:end]
        found = {}
        for name, ptr in ptrs.items():
            found[name] = int(np.flatnonzero(words == ptr)[-1])
        time_hits = []
        for s in sentinels:
            data.time = s
            raw = np.frombuffer(ctypes.string_at(addr, 8 * found["qpos"]), dtype=np.float64)
            time_hits.append(tuple(np.flatnonzero(raw == s)))
        if len(time_hits[0]) != 1 or time_hits[0] != time_hits[1]:
            raise NativeUnavailable("mjData.time not found unambiguously in the struct")
        found["time"] = int(time_hits[0][0])
    finally:
        data.time = saved
    if not found["time"] < found["qpos"] < found["qvel"] < found["ctrl"] < found["userdata"]:
        raise NativeUnavailable(f"unexpected mjData field order: {found}")
    return {k: 8 * v for k, v in found.items()}


def struct_offsets(model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, int]:
    """Byte offsets of time, qpos, qvel, ctrl, userdata in mjData (found once, verified on a second mjData)."""
    global _OFFSETS
    if _OFFSETS is None:
        first = _scan_offsets(data)
        if _scan_offsets(mujoco.MjData(model)) != first:
            raise NativeUnavailable("mjData field offsets differ between two mjData")
        _OFFSETS = first
    return _OFFSETS


# --------------------------------------------------------------------------- per-plant registration


class NativeHydraulics:
    """One mjData's row in the table, and the installer of the native callback.

    ``install()`` (called before every ``mj_step`` by the plant) re-writes the
    row if another registration took the slot, then installs the cfunc.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, rows: np.ndarray, qadr, vadr,
                 dt: float, limit: float, spool_gain: float = 1.0, null_offset=(0.0, 0.0, 0.0)):
        cf = load()
        self._pointer = cf.ctypes
        off = struct_offsets(model, data)
        words = np.zeros(ROW, dtype=np.int64)
        fwords = words.view(np.float64)
        self.key = int(data._address)
        words[[W_KEY, W_TIME, W_QPOS, W_QVEL, W_CTRL, W_USERDATA]] = [
            self.key, off["time"], off["qpos"], off["qvel"], off["ctrl"], off["userdata"]]
        words[W_QADR:W_QADR + 3] = np.asarray(qadr, dtype=np.int64)
        words[W_VADR:W_VADR + 3] = np.asarray(vadr, dtype=np.int64)
        fwords[W_DT] = float(dt)
        fwords[W_LIMIT] = float(limit)
        fwords[W_SPOOL] = float(spool_gain)
        fwords[W_OFFSET:W_OFFSET + 3] = np.asarray(null_offset, dtype=np.float64)
        rows = np.asarray(rows, dtype=np.float64)
        if rows.shape != (3, NPARAM):
            raise ValueError(f"actuator parameters must be (3, {NPARAM}), got {rows.shape}")
        fwords[W_PARAMS:W_PARAMS + 3 * NPARAM] = rows.ravel()
        if data.userdata.size < UD_SIZE or data.ctrl.size < 3:
            raise NativeUnavailable(f"the model needs nuserdata >= {UD_SIZE} and 3 actuators")
        self._words = words
        self._data = data  # keep the mjData (hence its address) alive while registered
        self.slot = _register(words)
        self._finalizer = weakref.finalize(self, _release, self.slot, self.key)

    def _ensure_registered(self) -> None:
        """Write this mjData's row again if another registration evicted it."""
        if _TABLE[self.slot * ROW + W_KEY] != self.key:
            self.slot = _register(self._words)
            self._finalizer.detach()
            self._finalizer = weakref.finalize(self, _release, self.slot, self.key)

    def install(self) -> None:
        """Make sure this mjData's row is in the table and the native callback is MuJoCo's."""
        self._ensure_registered()
        if mujoco.get_mjcb_control() is not self._pointer:  # setting costs ~1 us, asking 0.05
            mujoco.set_mjcb_control(self._pointer)

    def call(self, model: mujoco.MjModel) -> None:
        """Run the callback on this mjData now (what mj_forward would do to pressures and forces)."""
        self._ensure_registered()
        self._pointer(model._address, self.key)

    def release(self) -> None:
        self._finalizer()


_next_evict = 0


def _register(words: np.ndarray) -> int:
    """Write a row; reuse the row already keyed by this mjData, else a free one, else evict round-robin."""
    global _next_evict
    keys = _TABLE[W_KEY::ROW]
    key = words[W_KEY]
    same = np.flatnonzero(keys == key)
    free = np.flatnonzero(keys == 0)
    if same.size:
        slot = int(same[0])
        keys[same[1:]] = 0
    elif free.size:
        slot = int(free[0])
    else:
        slot = _next_evict
        _next_evict = (_next_evict + 1) % NSLOTS
    _TABLE[slot * ROW:(slot + 1) * ROW] = words
    return slot


def _release(slot: int, key: int) -> None:
    if _TABLE[slot * ROW + W_KEY] == key:
        _TABLE[slot * ROW:(slot + 1) * ROW] = 0


def is_native(callback) -> bool:
    """Whether ``callback`` (e.g. ``mujoco.get_mjcb_control()``) is this module's compiled callback."""
    return (_CFUNC is not None and isinstance(callback, ctypes._CFuncPtr)
            and ctypes.cast(callback, ctypes.c_void_p).value == _CFUNC.address)


# --------------------------------------------------------------------------- self-check


def self_check(model: mujoco.MjModel, state: mujoco.MjData, reference: mujoco.MjData, make_native) -> str:
    """Drive a copy of ``state`` under the native callback through the probe (:func:`callback.drive_probe`);
    empty if it ends bit-identical to ``reference``, the same probe under the Python callback (the plant's own
    check that it can be integrated, :meth:`Plant._check_integrable`).

    ``make_native(data)`` returns a :class:`NativeHydraulics` for ``data``.
    """
    d = mujoco.MjData(model)
    mujoco.mj_copyData(d, model, state)
    handle = make_native(d)
    try:
        _plant.drive_probe(model, d, handle.install)
    finally:
        handle.release()
    for name in ("qpos", "qvel", "userdata", "ctrl"):
        a, b = getattr(reference, name), getattr(d, name)
        if not np.array_equal(a, b):
            with np.errstate(all="ignore"):
                rel = np.nanmax(np.abs(a - b) / np.maximum(np.abs(a), 1e-300))
            return f"native and python callbacks differ in {name} (max relative {rel:.3g})"
    return ""


def cache_dir() -> str | None:
    """Where numba caches the callback (None before :func:`load`)."""
    return None if _CFUNC is None or not hasattr(_CFUNC._cache, "cache_path") else os.fspath(_CFUNC._cache.cache_path)
