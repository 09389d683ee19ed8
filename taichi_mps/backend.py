"""Taichi start-up: backend (arch) and precision, with one clear error when a backend is missing."""

import contextlib
import os
import sys
import tempfile

import taichi as ti

ARCHS = {"cpu": "cpu", "cuda": "cuda", "vulkan": "vulkan", "gpu": "gpu"}


class BackendError(RuntimeError):
    """The requested backend cannot be used here; the message says what to do instead."""


_current = {}


def init(arch="cpu", precision=None, debug=False):
    """ti.init for ``arch`` (cpu|cuda|vulkan|gpu) and ``precision`` (f32|f64; default f64 on cpu,
    f32 on GPUs). Returns (arch name actually used, precision name). Raises BackendError if the
    backend is unavailable (Taichi would otherwise fall back to cpu silently)."""
    if arch not in ARCHS:
        raise BackendError(f"--arch {arch}: use one of {', '.join(ARCHS)}")
    if precision is None:
        precision = "f64" if arch == "cpu" else "f32"
    if precision not in ("f32", "f64"):
        raise BackendError(f"--precision {precision}: use f32 or f64")
    fp = ti.f64 if precision == "f64" else ti.f32
    with _captured_stderr() as noise:
        ti.init(
            arch=getattr(ti, arch),
            default_fp=fp,
            default_ip=ti.i32,
            offline_cache=True,
            debug=debug,
            log_level=ti.WARN,
            random_seed=0,
            fast_math=fast_math(arch),
        )
    used = ti.lang.impl.current_cfg().arch
    used_name = {
        ti.x64: "cpu",
        ti.arm64: "cpu",
        ti.cuda: "cuda",
        ti.vulkan: "vulkan",
        ti.metal: "metal",
        ti.opengl: "opengl",
    }.get(used, str(used))
    fell_back = (arch != "gpu" and used_name != arch) or (arch == "gpu" and used_name == "cpu")
    if not fell_back and noise.text:
        sys.stderr.write(noise.text)  # Taichi's own warnings, when they are not about the fallback
    if arch != "gpu" and used_name != arch:
        raise BackendError(
            f"--arch {arch}: backend not available on this machine (Taichi fell back to {used_name}); use --arch cpu"
        )
    if arch == "gpu" and used_name == "cpu":
        raise BackendError("--arch gpu: no GPU backend available on this machine; use --arch cpu")
    if precision == "f64" and used_name in ("vulkan", "metal", "opengl"):
        ok = _f64_works()
        if not ok:
            raise BackendError(f"--precision f64 is not supported by {used_name} here; use --precision f32")
    _short_source_positions(not debug)
    _fast_template_keys()
    _current.update(arch=used_name, precision=precision, real=fp)
    return used_name, precision


def _short_source_positions(on=True):
    """Taichi 1.7's tracer formats the source position of every AST node it builds (the line and a
    caret line, through textwrap), whether an error comes or not: a third of each kernel's trace,
    which every start pays. Keep the position's first line (file, line, function), which is what a
    compile error then names; ``init(debug=True)`` (``on=False``) puts Taichi's full form back. The
    kernels compiled and the offline cache's keys do not change."""
    from taichi.lang.ast import ast_transformer_utils as tracer

    context = getattr(tracer, "ASTTransformerContext", None)
    if context is None or not hasattr(context, "get_pos_info"):
        return
    full = context.__dict__.get("_full_pos_info", context.get_pos_info)
    context._full_pos_info = full

    def get_pos_info(self, node):
        return f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'

    context.get_pos_info = get_pos_info if on else full


def _fast_template_keys():
    """Every kernel launch keys its template arguments, and each kernel here is a method of a
    ``ti.data_oriented`` object (``self`` a template). Taichi 1.7's key for such an object is a weak
    reference to it, reached after five failing ``isinstance`` tests, and each failing test on a
    data-oriented object runs its Python ``__getattribute__`` (the one ``ti.data_oriented`` installs) to
    read ``__class__``: about a fifth of a small case's step. Give those objects their key at once; every
    other argument goes the way it did. The keys, and so the kernels chosen, are Taichi's own."""
    import weakref

    from taichi.lang import kernel_impl

    mapper = getattr(kernel_impl, "TaichiCallableTemplateMapper", None)
    template = getattr(kernel_impl, "template", None)
    if mapper is None or template is None or not hasattr(mapper, "extract_arg"):
        return
    slow = mapper.__dict__.get("_slow_extract_arg", mapper.extract_arg)
    mapper._slow_extract_arg = staticmethod(slow)

    def extract_arg(arg, anno, arg_name):
        if getattr(type(arg), "_data_oriented", False) and isinstance(anno, template):
            return weakref.ref(arg)
        return slow(arg, anno, arg_name)

    mapper.extract_arg = staticmethod(extract_arg)


def fast_math(arch):
    """Taichi's fast_math (LLVM's unsafe floating-point flags), off on the cpu. With it, LLVM
    vectorizes the short neighbour loops (15-40 entries, gathered) and their reductions, which is
    slower (CHANGELOG.md has the figures). Strict IEEE arithmetic also makes the cpu results independent of the
    vectorizer's choices. GPUs keep it (their fast division and square root)."""
    return arch not in ("cpu",)


class _Captured:
    text = ""


@contextlib.contextmanager
def _captured_stderr():
    """Collect what ti.init writes to file descriptor 2 (Taichi's C++ logger, Vulkan loader): a
    missing backend prints several warning lines before falling back to cpu, where we want one."""
    out = _Captured()
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # stderr replaced (pytest capture, notebooks)
        yield out
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield out
        finally:
            sys.stderr.flush()
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            out.text = tmp.read().decode(errors="replace")


def _f64_works():
    f = ti.field(ti.f64, 2)

    @ti.kernel
    def k():
        f[0] = ti.sqrt(2.0) * 1.0000000001

    try:
        k()
        return abs(f.to_numpy()[0] - 1.4142135625) < 1e-8
    except Exception:  # noqa: BLE001
        return False


def serial_loops():
    """Run kernel loops serially on the cpu backend: on a few cores waking Taichi's thread pool
    costs more per loop than a serial sweep over tens of thousands of particles saves.
    TAICHI_MPS_CPU_PARALLEL=1
    turns the thread pool back on (many-core machines)."""
    return _current.get("arch") == "cpu" and os.environ.get("TAICHI_MPS_CPU_PARALLEL", "0") != "1"


def current():
    return dict(_current)


@ti.func
def not_finite(q, real: ti.template()):
    """NaN or ±inf, from the exponent bits: Taichi compiles with fast-math, under which ``q != q``
    and comparisons with NaN may be folded away."""
    bad = False
    if ti.static(real == ti.f64):
        b = ti.bit_cast(ti.cast(q, ti.f64), ti.i64)
        bad = (b & ti.i64(0x7FF0000000000000)) == ti.i64(0x7FF0000000000000)
    else:
        b = ti.bit_cast(ti.cast(q, ti.f32), ti.i32)
        bad = (b & 0x7F800000) == 0x7F800000
    return bad
