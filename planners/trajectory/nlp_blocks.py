"""A sparse NLP assembled from mapped constraint blocks, with exact derivatives per block.

A collocation NLP repeats a few small constraint functions over hundreds of grid points. CasADi's
automatic Jacobian and Hessian of such an MX graph colour the whole problem and sweep every
mapped function once per colour; here each block instead gets its own symbolic SX Jacobian and
Hessian of λᵀc (small and dense), evaluated with ``map`` over the block's items and scattered
into the global sparse matrices by one constant sparse matrix product. The derivatives are the
same exact first and second derivatives, at a fraction of the cost.

Optional: the per-block derivative functions can be compiled with the system C compiler, and
the compiled libraries kept in a cache directory keyed by a hash of their C source (the source
depends on the robot and the block structure, not on the waypoints or bounds: those are
parameters), so that only the first problem of a kind pays the compile time. Each block also
gets a record there, keyed by a hash of its own constraint function (its derivatives follow
from it), naming its compiled functions and their sparsity: a block met before is loaded
without building its symbolic derivatives or generating their C source again.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class ConstraintBlock:
    """``items`` copies of ``lower <= function(x[var_index[:, i]], params[:, i]) <= upper``.

    ``function`` is an SX function (local variables (n_l,), parameters (n_p,)) -> (m,).
    """

    name: str
    function: ca.Function
    var_index: np.ndarray  # (n_l, items) global variable indices
    params: np.ndarray  # (n_p, items)
    lower: np.ndarray  # (m, items)
    upper: np.ndarray  # (m, items)

    @property
    def items(self) -> int:
        return int(self.var_index.shape[1])

    @property
    def rows_per_item(self) -> int:
        return int(self.function.size1_out(0))


@dataclass(frozen=True)
class ConstraintGroup:
    """Rows ``start:stop`` of g belong to block ``name`` (``rows_per_item`` rows per item, item
    by item); ``anchors`` (items,): each item's first local variable (its global index), which
    names the item (the grid point, interval or stage it constrains) across problems."""

    name: str
    start: int
    stop: int
    rows_per_item: int
    anchors: np.ndarray


@dataclass(frozen=True)
class BlockNlp:
    """``nlpsol`` inputs: the problem dict and the custom ``jac_g`` / ``hess_lag`` options."""

    problem: dict
    options: dict
    lbg: np.ndarray
    ubg: np.ndarray
    groups: tuple[ConstraintGroup, ...]


def match_anchors(old: np.ndarray, new: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Items of ``new`` anchors found among ``old`` ones (``ConstraintGroup.anchors``): a mask
    over ``new`` and, for the found ones, their positions in ``old``."""
    if old.size == 0:
        return np.zeros(new.shape, dtype=bool), np.zeros(0, dtype=int)
    order = np.argsort(old)
    at = order[np.minimum(np.searchsorted(old, new, sorter=order), old.size - 1)]
    found = old[at] == new
    return found, at[found]


def compiler_available() -> bool:
    """Whether CasADi's ``shell`` JIT can find a C compiler (``gcc``, ``cc`` or ``clang``)."""
    return any(shutil.which(cc) for cc in ("gcc", "cc", "clang"))


def default_cache_dir() -> Path:
    """Where compiled derivative libraries are kept: ``$SURFACE_FINISH_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/surface-finish/nlp_blocks`` (``~/.cache/...``)."""
    if os.environ.get("SURFACE_FINISH_CACHE_DIR"):
        return Path(os.environ["SURFACE_FINISH_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "surface-finish" / "nlp_blocks"


def assemble_nlp(
    n_variables: int,
    objective_weights: np.ndarray,
    blocks: list[ConstraintBlock],
    jit: bool = False,
    cache_dir: str | Path | None = None,
) -> BlockNlp:
    """Linear objective ``objective_weights · x`` subject to ``blocks`` (in this row order).

    ``jit``: compile the per-block Jacobian and Hessian functions (C compiler); ``cache_dir``:
    keep and reuse the compiled libraries there (``None``: compile into a temporary folder).
    """
    x = ca.MX.sym("x", n_variables)
    p = ca.MX.sym("p", 0)
    lam_f = ca.MX.sym("lam_f")
    n_g = sum(b.items * b.rows_per_item for b in blocks)
    lam_g = ca.MX.sym("lam_g", n_g)
    g_parts, j_vals, j_rows, j_cols, h_vals, h_rows, h_cols, groups = [], [], [], [], [], [], [], []
    lbg, ubg, row = [], [], 0
    derivatives = _block_derivatives(blocks, jit, cache_dir)
    for block, d in zip(blocks, derivatives, strict=True):
        f_val, f_jac, f_hess = d.value, d.jac, d.hess
        n_l, m, items = block.var_index.shape[0], block.rows_per_item, block.items
        local = ca.reshape(x[block.var_index.ravel("F").tolist()], n_l, items)
        params = ca.DM(block.params)
        g_parts.append(ca.vec(f_val.map(items)(local, params)))
        # Jacobian entries: item i, local nonzero e -> (row + i m + r_e, var_index[c_e, i]).
        r_e, c_e = d.jac_pattern
        item = np.arange(items)
        j_rows.append((row + item[:, None] * m + r_e[None, :]).ravel())
        j_cols.append(block.var_index[c_e, :].T.ravel())
        j_vals.append(ca.vec(f_jac.map(items)(local, params)))
        # Hessian entries (upper triangle in global indices): λ of the block's rows.
        r_e, c_e = d.hess_pattern
        if r_e.size:
            lam_loc = ca.reshape(lam_g[row:row + m * items], m, items)
            a, b = block.var_index[r_e, :].T.ravel(), block.var_index[c_e, :].T.ravel()
            h_rows.append(np.minimum(a, b))
            h_cols.append(np.maximum(a, b))
            h_vals.append(ca.vec(f_hess.map(items)(local, params, lam_loc)))
        groups.append(ConstraintGroup(block.name, row, row + m * items, m,
                                      block.var_index[0].copy()))
        lbg.append(block.lower.ravel("F"))
        ubg.append(block.upper.ravel("F"))
        row += m * items
    g = ca.vertcat(*g_parts)
    jac_g = _scatter(n_g, n_variables, np.concatenate(j_rows), np.concatenate(j_cols),
                     ca.vertcat(*j_vals))
    hess = _scatter(n_variables, n_variables, np.concatenate(h_rows) if h_rows else [],
                    np.concatenate(h_cols) if h_cols else [],
                    ca.vertcat(*h_vals) if h_vals else ca.MX(0, 1))
    weights = ca.DM(np.asarray(objective_weights, dtype=float))
    options = {
        "jac_g": ca.Function("nlp_jac_g", [x, p], [g, jac_g], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess],
                                ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]),
    }
    return BlockNlp({"x": x, "f": ca.dot(weights, x), "g": g}, options,
                    np.concatenate(lbg), np.concatenate(ubg), tuple(groups))


@dataclass(frozen=True)
class _Derivatives:
    """One item's functions: c(l, par), nonzeros of ∂c/∂l, nonzeros of triu ∇²(λᵀc), and the
    local (row, column) patterns of those nonzeros."""

    value: ca.Function
    jac: ca.Function
    hess: ca.Function
    jac_pattern: tuple[np.ndarray, np.ndarray]
    hess_pattern: tuple[np.ndarray, np.ndarray]


def _block_derivatives(blocks: list[ConstraintBlock], jit: bool,
                       cache_dir: str | Path | None) -> list[_Derivatives]:
    """Each block's derivative functions: from its cache record where one is intact (jit with
    ``cache_dir``), else built, compiled (``jit``) and recorded."""
    keys = [_block_key(b) for b in blocks] if jit and cache_dir is not None else None
    out: list[_Derivatives | None] = [None] * len(blocks)
    if keys is not None:
        out = [_load_record(Path(cache_dir), key, b) for key, b in zip(keys, blocks, strict=True)]
    todo = [i for i, d in enumerate(out) if d is None]
    built = [_derivative_functions(blocks[i]) for i in todo]
    if jit and built:
        libraries = _compile_libraries([f for d in built for f in (d.jac, d.hess)], cache_dir)
        for k, (i, d) in enumerate(zip(todo, built, strict=True)):
            (jac, jac_library), (hess, hess_library) = libraries[2 * k], libraries[2 * k + 1]
            out[i] = _Derivatives(d.value, jac, hess, d.jac_pattern, d.hess_pattern)
            if keys is not None:
                _store_record(Path(cache_dir), keys[i], (jac_library, hess_library), out[i])
    else:
        for i, d in zip(todo, built, strict=True):
            out[i] = d
    return out  # type: ignore[return-value]


def _block_key(block: ConstraintBlock) -> str:
    """Hash of a block's constraint function (its derivatives and their code follow from it),
    the CasADi version and the compiler settings."""
    text = "\n".join([block.function.serialize(), ca.__version__, *_COMPILE_FLAGS])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _record_path(cache: Path, key: str) -> Path:
    return cache / f"nlp_block_{key}_v2.npz"


def _load_record(cache: Path, key: str, block: ConstraintBlock) -> _Derivatives | None:
    """The block's derivatives from its record and intact library; ``None`` if either is
    missing or damaged."""
    try:
        with np.load(_record_path(cache, key), allow_pickle=False) as record:
            libraries = [Path(str(p)) for p in record["libraries"]]
            names = [str(n) for n in record["names"]]
            patterns = [record[k].astype(int) for k in ("jac_r", "jac_c", "hess_r", "hess_c")]
    except (OSError, KeyError, ValueError):
        return None
    if any(lib.parent != cache or not _intact(lib) for lib in libraries):
        return None
    return _Derivatives(_symbolic(block)[3], ca.external(names[0], str(libraries[0])),
                        ca.external(names[1], str(libraries[1])), (patterns[0], patterns[1]),
                        (patterns[2], patterns[3]))


def _store_record(cache: Path, key: str, libraries: tuple[str, str], d: _Derivatives) -> None:
    """Write a block's record: the libraries of its Jacobian and Hessian, their names and
    sparsity (atomically: a temporary name, then a rename); skipped where a library is not
    in the cache (not writable)."""
    if any(Path(lib).parent != cache for lib in libraries):
        return
    target = _record_path(cache, key)
    partial = target.with_name(f"{target.stem}.{os.getpid()}.tmp.npz")
    try:
        np.savez(partial, libraries=np.array(libraries), names=np.array([d.jac.name(),
                                                                      d.hess.name()]),
                 jac_r=d.jac_pattern[0], jac_c=d.jac_pattern[1], hess_r=d.hess_pattern[0],
                 hess_c=d.hess_pattern[1])
        os.replace(partial, target)
    except OSError:
        return


def _symbolic(block: ConstraintBlock) -> tuple[ca.SX, ca.SX, ca.SX, ca.Function]:
    """The block's local variables, parameters, constraint expression and its value function
    (it stays SX: nlpsol differentiates it)."""
    loc, par = ca.SX.sym("l", block.var_index.shape[0]), ca.SX.sym("par", block.params.shape[0])
    c = block.function(loc, par)
    return loc, par, c, ca.Function(f"{block.function.name()}_g", [loc, par], [c])


def _derivative_functions(block: ConstraintBlock) -> _Derivatives:
    loc, par, c, value = _symbolic(block)
    lam = ca.SX.sym("lam", block.rows_per_item)
    jac = ca.jacobian(c, loc)
    hess = ca.triu(ca.hessian(ca.dot(lam, c), loc)[0])
    fid = block.function.name()

    def pattern(sp: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
        return np.array(sp.row(), dtype=int), np.array(sp.get_col(), dtype=int)

    return _Derivatives(
        value,
        ca.Function(f"{fid}_jac", [loc, par], [jac.nz[:]]),
        ca.Function(f"{fid}_hessian", [loc, par, lam], [hess.nz[:]]),
        pattern(jac.sparsity()), pattern(hess.sparsity()))


# -O0: -O1 saves less solve time than it adds compilation on a cold cache, and -O2 compiles
# longer still (measured: docs/planner.md, "Tried, not adopted" and "Figures formerly in the
# code")
_COMPILE_FLAGS = ("-O0", "-fPIC", "-shared")


def _compile(functions: list[ca.Function], cache_dir: str | Path | None = None
             ) -> list[ca.Function]:
    """``functions`` compiled (``_COMPILE_FLAGS``) in two C files built in parallel, loaded
    with ``casadi.external``; with ``cache_dir`` each library is first looked up there by a
    hash of its source, compiler and flags, and stored there once compiled."""
    return [f for f, _ in _compile_libraries(functions, cache_dir)]


def _compile_libraries(functions: list[ca.Function], cache_dir: str | Path | None = None
                       ) -> list[tuple[ca.Function, str]]:
    """``_compile``, each function with the path of the library it was loaded from."""
    compiler = next(shutil.which(cc) for cc in ("gcc", "cc", "clang") if shutil.which(cc))
    flags = list(_COMPILE_FLAGS)
    order = sorted(range(len(functions)), key=lambda i: -functions[i].n_instructions())
    files: list[list[int]] = [[], []]
    load = [0, 0]
    for i in order:  # greedy balance of the instruction counts
        k = int(np.argmin(load))
        files[k].append(i)
        load[k] += functions[i].n_instructions()
    cache = Path(cache_dir) if cache_dir is not None else None
    out: list[tuple[ca.Function, str] | None] = [None] * len(functions)
    with tempfile.TemporaryDirectory() as folder:
        jobs = []
        for k, members in enumerate(f for f in files if f):
            gen = ca.CodeGenerator(f"nlp_blocks_{k}.c")
            for i in members:
                gen.add(functions[i])
            source = gen.generate(folder + os.sep)
            digest = hashlib.sha256(Path(source).read_bytes()
                                    + " ".join([compiler, *flags]).encode()).hexdigest()[:24]
            cached = cache / f"nlp_blocks_{digest}.so" if cache is not None else None
            if cached is not None and _intact(cached):
                jobs.append((members, str(cached), None, None))
                continue
            library = os.path.join(folder, f"nlp_blocks_{k}.so")
            jobs.append((members, library, cached, subprocess.Popen(
                [compiler, *flags, source, "-o", library],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)))
        for members, library, cached, job in jobs:
            if job is not None:
                _, err = job.communicate()
                if job.returncode != 0:
                    raise RuntimeError(
                        f"compiling the NLP derivatives failed: {err.decode()[:500]}")
                if cached is not None:
                    library = _store(Path(library), cached)
            for i in members:
                out[i] = (ca.external(functions[i].name(), library), library)
    return out  # type: ignore[return-value]


def _checksum_file(library: Path) -> Path:
    return library.with_suffix(".sha256")


def _intact(library: Path) -> bool:
    """Whether a cached ``library`` is the one that was stored: its SHA-256 matches the one
    recorded beside it (a truncated or overwritten ``.so`` would crash the process when
    loaded, so it is compiled again instead)."""
    try:
        recorded = _checksum_file(library).read_text().strip()
        return hashlib.sha256(library.read_bytes()).hexdigest() == recorded
    except OSError:
        return False


def _store(library: Path, cached: Path) -> str:
    """Copy a freshly compiled ``library`` to ``cached`` with its SHA-256 beside it (each a
    temporary name, then an atomic rename: safe under concurrent runs; the checksum last, so
    a library without a matching checksum is never trusted) and return that path; the
    library's own path if the cache folder is not writable."""
    try:
        cached.parent.mkdir(parents=True, exist_ok=True)
        data = library.read_bytes()
        checksum = hashlib.sha256(data).hexdigest().encode()
        for target, payload in ((cached, data), (_checksum_file(cached), checksum)):
            partial = target.with_suffix(f"{target.suffix}.{os.getpid()}.tmp")
            partial.write_bytes(payload)
            os.replace(partial, target)
        return str(cached)
    except OSError:
        return str(library)


def _scatter(n_rows: int, n_cols: int, rows, cols, values: ca.MX) -> ca.MX:
    """Sparse (n_rows, n_cols) MX with ``values`` at (rows, cols); duplicates are summed."""
    rows, cols = np.asarray(rows, dtype=int), np.asarray(cols, dtype=int)
    sp, mapping = ca.Sparsity.triplet(n_rows, n_cols, rows.tolist(), cols.tolist(), True)
    mapping = np.asarray(mapping, dtype=int)
    if np.array_equal(mapping, np.arange(mapping.size)) and mapping.size == sp.nnz():
        return ca.MX(sp, values)
    gather = ca.DM(ca.Sparsity.triplet(sp.nnz(), mapping.size, mapping.tolist(),
                                       list(range(mapping.size))), 1.0)
    return ca.MX(sp, ca.mtimes(gather, values))
