"""Optional C code generation of the per-node CasADi functions.

When a C compiler is present (``$CC``, else ``gcc`` or ``cc`` on the PATH), :func:`compile_functions`
writes a CasADi function as C (``casadi.CodeGenerator``), compiles it into a shared library and
loads it back (``casadi.external``); the library is cached in ``$PINPED_CACHE_DIR`` (default
``$XDG_CACHE_HOME/pinped/codegen``, i.e. ``~/.cache/pinped/codegen``) under the SHA-256 of the
serialized function, compiler and flags, so the same problem compiles once per machine (the per-node
functions do not depend on the node count). Without a compiler, or if anything fails (a failing
compile is logged), the CasADi interpreter is used: the same values (to rounding), more slowly.

Which functions (``PINPED_CODEGEN`` or the ``option`` argument): ``auto`` (default) compiles a function
when it pays, :func:`worth_compiling`; ``1`` / ``all`` / True compiles every function; ``0`` / False none.
Measured (pedaling, 201 nodes, load average ~4-10 on 2 cores): the Hessian function (45,760
instructions) takes 113 ms per call interpreted, 9 ms compiled with -O1 (34 ms with -O0), and ~25 s of
gcc -O1; functions of up to ~10,000 instructions compile in 1-2 s.
"""
from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)

#: environment switch: "0", "false", "no" or "off" disables code generation
ENV = "PINPED_CODEGEN"
#: compiler flags (-O1: -O2 is little faster on these straight-line functions and compiles ~1.5x longer)
CFLAGS = ("-O1", "-shared", "-fPIC")
#: ``auto``: compile when a call would cost the interpreter at least this many instructions x nodes
#: (~10 ns each: ~0.1 ms) and the function is small (quick to compile) ...
AUTO_MIN_WORK = 10_000
AUTO_SMALL = 20_000
#: ... or when a call would cost at least this many (~30 ms), whatever the compile time
AUTO_LARGE_WORK = 3_000_000


def mode(option=None) -> str:
    """'auto', 'all' or 'none' from ``option`` (None: the ``PINPED_CODEGEN`` variable; True = all,
    False = none, or one of those strings)."""
    if option is None:
        option = os.environ.get(ENV, "auto")
    if option is True or option is False:
        return "all" if option else "none"
    text = str(option).strip().lower()
    if text in ("0", "false", "no", "off", "none"):
        return "none"
    if text in ("1", "true", "yes", "on", "all"):
        return "all"
    return "auto"


def worth_compiling(f: ca.Function, nodes: int) -> bool:
    """The ``auto`` rule: instructions x nodes >= AUTO_MIN_WORK for a function of at most AUTO_SMALL
    instructions, or >= AUTO_LARGE_WORK for any."""
    work = f.n_instructions() * nodes
    return work >= AUTO_LARGE_WORK or (work >= AUTO_MIN_WORK and f.n_instructions() <= AUTO_SMALL)


def compiler() -> str | None:
    """The C compiler to use, or None (then no code generation)."""
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc)
    return shutil.which("gcc") or shutil.which("cc")


def enabled(option=None) -> bool:
    """Whether any C may be generated: :func:`mode` is not 'none' and a compiler is present."""
    return mode(option) != "none" and compiler() is not None


def cache_dir() -> Path:
    """Where the compiled libraries live."""
    if os.environ.get("PINPED_CACHE_DIR"):
        return Path(os.environ["PINPED_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "pinped" / "codegen"


def _source(f: ca.Function) -> str:
    cg = ca.CodeGenerator(f"{f.name()}.c", {"with_header": False})
    cg.add(f)
    return cg.dump()


def chosen_functions(funs: dict, option=None, nodes=1) -> frozenset:
    """The names of the functions of ``funs`` that :func:`compile_functions` compiles."""
    if not enabled(option):
        return frozenset()
    if mode(option) == "all":
        return frozenset(funs)
    return frozenset(k for k, f in funs.items() if worth_compiling(f, nodes))


def compile_functions(funs: dict, option=None, nodes=1) -> tuple[dict, dict]:
    """{name: casadi.Function} -> ({name: Function}, info). Each per-node function (evaluated at
    ``nodes`` nodes per call) is replaced by its compiled copy (same inputs, outputs and sparsity)
    as :func:`mode` says; the others are returned unchanged. The missing libraries are compiled in
    parallel. ``info``: mode, compiled (bool per name), cache hits, compile seconds (wall, this call)."""
    how = mode(option)
    info = dict(mode=how, compiled=dict.fromkeys(funs, False), cache_hits=0, compile_s=0.0)
    if not enabled(option):
        return dict(funs), info
    if how == "auto":
        chosen = {k: funs[k] for k in chosen_functions(funs, option, nodes)}
        out, sub = compile_functions(chosen, "all", nodes) if chosen else ({}, info)
        info.update(cache_hits=sub["cache_hits"], compile_s=sub["compile_s"])
        info["compiled"].update({k: v for k, v in sub["compiled"].items() if k in chosen})
        return {**funs, **out}, info
    cc = compiler()
    out = dict(funs)
    try:
        folder = cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        jobs = {}
        t0 = time.perf_counter()
        for name, f in funs.items():
            # key: the serialized function (2-3x quicker than generating the C source)
            key = hashlib.sha256(f.serialize().encode() + ("\0" + " ".join(CFLAGS) + "\0" + ca.__version__
                                                           + "\0" + cc).encode()).hexdigest()[:24]
            lib = folder / f"{f.name()}_{key}.so"
            if lib.exists():
                info["cache_hits"] += 1
                jobs[name] = (lib, None, None)
                continue
            tmpdir = tempfile.mkdtemp(prefix="pinped_cg_", dir=folder)
            c_file = Path(tmpdir) / f"{f.name()}.c"
            c_file.write_text(_source(f))
            tmp_lib = Path(tmpdir) / lib.name
            proc = subprocess.Popen([cc, *CFLAGS, "-o", str(tmp_lib), str(c_file), "-lm"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            jobs[name] = (lib, proc, tmpdir)
        if any(p is not None for _, p, _ in jobs.values()):
            log.info("compiling %d CasADi function(s) to C with %s (first use; cached in %s)",
                     sum(p is not None for _, p, _ in jobs.values()), cc, folder)
        for name, (lib, proc, tmpdir) in jobs.items():
            if proc is not None:
                _, err = proc.communicate()
                if proc.returncode == 0:
                    os.replace(Path(tmpdir) / lib.name, lib)  # atomic: a library is whole or absent
                else:
                    log.warning("C compilation of CasADi function '%s' failed (%s); using the interpreter",
                                name, err.strip().splitlines()[-1] if err.strip() else proc.returncode)
                shutil.rmtree(tmpdir, ignore_errors=True)
            if lib.exists():
                out[name] = ca.external(funs[name].name(), str(lib))
                info["compiled"][name] = True
        info["compile_s"] = time.perf_counter() - t0
    except (OSError, RuntimeError) as e:  # unwritable cache, loader error: the interpreter still works
        log.warning("CasADi code generation unavailable (%s); using the interpreter", e)
        return dict(funs), dict(info, compiled=dict.fromkeys(funs, False))
    return out, info
