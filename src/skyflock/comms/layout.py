"""The wire layout of skyflock's message types, read from their one declaration.

Each wire type is declared once, in :mod:`skyflock.comms.messages`, as the
binding's ``IdlStruct`` dataclass: field order, IDL types, key, ``@final`` and
type name are what cyclonedds reads there, and each field's unit and comment
ride along as dataclass field metadata (:func:`note`). :func:`layout` reads a
declaration the way the binding does into a :class:`Layout`, an ordered table
of :class:`Field` rows (name, element type, array length, key, unit, comment),
and everything else that has to agree with the binding byte for byte is
derived from that table here:

- :func:`idl`: the IDL text, for Cyclone's ``idlc`` and other vendors' code
  generators (``tests/interop/skyflock.idl`` is ``python -m skyflock.comms.layout``);
- :func:`xcdr1_format` and :func:`xcdr1_dtype`: a serialized sample (XCDR1,
  little endian, 4-byte header) as a :class:`struct.Struct` format and as a
  NumPy record, for :mod:`skyflock.comms.codec`;
- :func:`c_dtype` and :func:`c_offsets`: the C struct Cyclone's C API reads and
  writes, for :mod:`skyflock.comms.cvehicle` (which turns them into ops).

Fields that share a ``block`` (consecutive, one element type) are one
sub-array column in the NumPy views: VehicleState's five 3-vectors are the
``values`` column, 15 doubles, as the batch kernels read them.
"""

from __future__ import annotations

import dataclasses
import functools
import sys
import typing
from collections.abc import Mapping
from typing import Any

import cyclonedds.idl.types as t
import numpy as np
from cyclonedds.idl import IdlStruct

#: The first lines of tests/interop/skyflock.idl.
IDL_HEADER = """\
// The skyflock wire types, for other DDS vendors' code generators: @final (XCDR1),
// keyed, fully qualified names skyflock::<Type>. Generated from the declarations in
// skyflock.comms.messages by `python -m skyflock.comms.layout`: do not edit by hand
// (tests/test_interop.py checks that this file is what they generate).
"""

XCDR1_HEADER = 4  # bytes of the encapsulation header before an XCDR1 body
XCDR1_PAD_TO = 4  # a serialized sample is padded to a multiple of this many bytes


@dataclasses.dataclass(frozen=True)
class Primitive:
    """An IDL primitive type as each consumer spells it."""

    name: str  # cyclonedds.idl.types name (and IDL 4 name, but for floats)
    idl: str  # IDL spelling
    code: str  # struct format character
    size: int  # [bytes]; XCDR1 aligns it to min(size, 8)
    kind: str  # NumPy kind: "i" signed, "u" unsigned, "f" floating point

    @property
    def numpy(self) -> str:
        """The little-endian NumPy type string, e.g. ``<f8``."""
        return f"<{self.kind}{self.size}"


PRIMITIVES = {p.name: p for p in (
    Primitive("int8", "int8", "b", 1, "i"), Primitive("uint8", "uint8", "B", 1, "u"),
    Primitive("int16", "int16", "h", 2, "i"), Primitive("uint16", "uint16", "H", 2, "u"),
    Primitive("int32", "int32", "i", 4, "i"), Primitive("uint32", "uint32", "I", 4, "u"),
    Primitive("int64", "int64", "q", 8, "i"), Primitive("uint64", "uint64", "Q", 8, "u"),
    Primitive("float32", "float", "f", 4, "f"), Primitive("float64", "double", "d", 8, "f"),
)}


def note(comment: str = "", unit: str = "", block: str = "") -> dict[str, str]:
    """Field metadata for a wire type's declaration: ``field(metadata=note(...))``.

    ``unit`` in brackets and ``comment`` go into the IDL; ``block`` names the NumPy
    column that this field shares with its neighbours of the same block."""
    return {"comment": comment, "unit": unit, "block": block}


@dataclasses.dataclass(frozen=True)
class Field:
    """One row of a layout: a member of the IDL struct, in declaration order."""

    name: str
    element: Primitive | Layout | type[str]  # a primitive, a nested struct, or str (string)
    length: int | None = None  # fixed array length; None: not an array
    sequence: bool = False  # an unbounded sequence of ``element``
    key: bool = False
    unit: str = ""
    comment: str = ""
    block: str = ""

    @property
    def count(self) -> int:
        """How many elements a fixed-size field holds (1 for a scalar)."""
        return self.length or 1


@dataclasses.dataclass(frozen=True)
class Layout:
    """A wire type: its fully qualified name, extensibility and fields, in order."""

    typename: str  # "module::Name"
    extensibility: str  # "final", "appendable" or "mutable"
    fields: tuple[Field, ...]
    doc: str = ""  # one line, for the IDL

    @property
    def module(self) -> str:
        return self.typename.rpartition("::")[0]

    @property
    def name(self) -> str:
        return self.typename.rpartition("::")[2]

    @property
    def keys(self) -> tuple[Field, ...]:
        return tuple(f for f in self.fields if f.key)


@dataclasses.dataclass(frozen=True)
class Column:
    """One field of the NumPy views: a field, or a run of fields of one block."""

    name: str
    element: Primitive
    fields: tuple[Field, ...]

    @property
    def count(self) -> int:
        return sum(f.count for f in self.fields)

    @property
    def shape(self) -> tuple[int, ...]:
        """() for one scalar field, else (elements,)."""
        single = len(self.fields) == 1 and self.fields[0].length is None
        return () if single else (self.count,)


# -- reading a declaration ---------------------------------------------------------------------


@functools.cache
def layout(cls: type[IdlStruct]) -> Layout:
    """The layout of an ``IdlStruct`` dataclass, read as the binding reads it."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls.__name__}: declare it a @dataclass (the field table is its fields)")
    extensibility = cls.__idl_annotations__.get("extensibility")
    if extensibility is None:
        raise TypeError(f"{cls.__name__}: declare its extensibility (@final for XCDR1 peers)")
    hints = typing.get_type_hints(cls, include_extras=True)
    annotations = cls.__idl_field_annotations__
    fields = tuple(_field(cls, f, hints[f.name], annotations.get(f.name, {}))
                   for f in dataclasses.fields(cls))
    doc = (cls.__doc__ or "").strip().split("\n\n")[0]
    return Layout(cls.__idl_typename__, extensibility, fields, " ".join(doc.split()))


def _field(cls: type, f: dataclasses.Field, hint: Any, idl: Mapping[str, Any]) -> Field:
    meta = {k: f.metadata.get(k, "") for k in ("comment", "unit", "block")}
    element, length, sequence = _type(cls, f.name, hint)
    return Field(f.name, element, length, sequence, bool(idl.get("key")), **meta)


def _type(cls: type, name: str, hint: Any) -> tuple[Primitive | Layout | type[str], int | None,
                                                   bool]:
    """(element, array length, is a sequence) of one field's type hint."""
    if hint is str:
        return str, None, False
    if isinstance(hint, type) and issubclass(hint, IdlStruct):
        return layout(hint), None, False
    if typing.get_origin(hint) is typing.Annotated:
        holder = typing.get_args(hint)[1]
        if isinstance(holder, str) and holder in PRIMITIVES:
            return PRIMITIVES[holder], None, False
        if isinstance(holder, t.array):
            return _type(cls, name, holder.subtype)[0], holder.length, False
        if isinstance(holder, t.sequence) and holder.max_length is None:
            return _type(cls, name, holder.subtype)[0], None, True
    raise TypeError(f"{cls.__name__}.{name}: {hint!r} is not a type this layout supports")


# -- IDL ---------------------------------------------------------------------------------------


def idl(*types: type[IdlStruct], header: str = "") -> str:
    """The IDL of ``types``, in this order (a nested struct before its users), one module."""
    layouts = [layout(cls) for cls in types]
    modules = {lay.module for lay in layouts}
    if len(modules) != 1 or not next(iter(modules)):
        raise ValueError(f"idl: the types must share one module, got {sorted(modules)}")
    body = "\n".join(_idl_struct(lay) for lay in layouts)
    return f"{header}module {layouts[0].module} {{\n{body}}};\n"


def _idl_struct(lay: Layout) -> str:
    decls = [_idl_decl(f) for f in lay.fields]
    width = max(len(d) for d in decls) + 2
    lines = [f"  // {lay.doc}"] if lay.doc else []
    lines += [f"  @{lay.extensibility}", f"  struct {lay.name} {{"]
    for f, decl in zip(lay.fields, decls, strict=True):
        comment = " ".join(s for s in (f"[{f.unit}]" if f.unit else "", f.comment) if s)
        lines.append(f"    {decl.ljust(width)}// {comment}" if comment else f"    {decl}")
    return "\n".join([*lines, "  };", ""])


def _idl_decl(f: Field) -> str:
    if f.element is str:
        spelled = "string"
    elif isinstance(f.element, Layout):
        spelled = f.element.name
    else:
        spelled = typing.cast(Primitive, f.element).idl
    if f.sequence:
        spelled = f"sequence<{spelled}>"
    size = f"[{f.length}]" if f.length is not None else ""
    return f"{'@key ' if f.key else ''}{spelled} {f.name}{size};"


# -- fixed-size views: struct format, NumPy records, C struct ----------------------------------


def columns(lay: Layout) -> tuple[Column, ...]:
    """The NumPy columns of a fixed-size layout (primitives and arrays of them only)."""
    out: list[Column] = []
    for f in lay.fields:
        if not isinstance(f.element, Primitive) or f.sequence:
            raise ValueError(f"{lay.typename}.{f.name}: not fixed-size, no fixed layout")
        last = out[-1] if out else None
        if f.block and last and last.name == f.block and last.element == f.element:
            out[-1] = Column(f.block, f.element, (*last.fields, f))
        elif f.block and any(c.name == f.block for c in out):
            raise ValueError(f"{lay.typename}.{f.name}: block {f.block!r} is not contiguous")
        else:
            out.append(Column(f.block or f.name, f.element, (f,)))
    return tuple(out)


def _xcdr1_offsets(cols: tuple[Column, ...]) -> tuple[list[int], int]:
    """Each column's offset in an XCDR1 body (natural alignment, at most 8), and the body size."""
    offsets, at = [], 0
    for c in cols:
        at += -at % min(c.element.size, 8)
        offsets.append(at)
        at += c.count * c.element.size
    return offsets, at


def _trailing_pad(body: int) -> int:
    return -(XCDR1_HEADER + body) % XCDR1_PAD_TO


def xcdr1_size(lay: Layout) -> int:
    """Bytes of a serialized sample before the trailing padding: header and body, what the
    binding's ``serialize()`` returns."""
    return XCDR1_HEADER + _xcdr1_offsets(columns(lay))[1]


def xcdr1_format(lay: Layout) -> str:
    """A :mod:`struct` format for one serialized sample: header (``4s``), the fields, padding."""
    cols = columns(lay)
    offsets, body = _xcdr1_offsets(cols)
    parts, at = ["<4s"], 0
    for c, off in zip(cols, offsets, strict=True):
        parts.append(f"{off - at}x" if off > at else "")
        parts.append(f"{c.count}{c.element.code}" if c.shape else c.element.code)
        at = off + c.count * c.element.size
    pad = _trailing_pad(body)
    return "".join(parts) + (f"{pad}x" if pad else "")


def xcdr1_items(lay: Layout) -> list[int | slice]:
    """Where each field is in the tuple ``struct.unpack(xcdr1_format(lay), ...)`` returns: an
    index for a scalar, a slice for an array (item 0 is the header)."""
    out: list[int | slice] = []
    at = 1
    for f in lay.fields:
        out.append(at if f.length is None else slice(at, at + f.length))
        at += f.count
    return out


def xcdr1_dtype(lay: Layout) -> np.dtype:
    """One serialized sample as a NumPy record: ``header``, the columns, trailing ``pad``."""
    cols = columns(lay)
    offsets, body = _xcdr1_offsets(cols)
    names = ["header", *(c.name for c in cols)]
    formats: list[Any] = [f"V{XCDR1_HEADER}"]
    formats += [(c.element.numpy, c.shape) if c.shape else c.element.numpy for c in cols]
    offs = [0, *(XCDR1_HEADER + o for o in offsets)]
    pad = _trailing_pad(body)
    if pad:
        names, formats, offs = [*names, "pad"], [*formats, f"V{pad}"], [*offs, XCDR1_HEADER + body]
    return np.dtype({"names": names, "formats": formats, "offsets": offs,
                     "itemsize": XCDR1_HEADER + body + pad})


def c_dtype(lay: Layout) -> np.dtype:
    """The C struct of a fixed-size layout (C alignment), as ``idlc`` declares it."""
    return np.dtype([(c.name, c.element.numpy, c.shape) for c in columns(lay)], align=True)


def c_offsets(lay: Layout) -> dict[str, int]:
    """Each field's byte offset in the C struct (fields in a block: within its column)."""
    placed: Mapping[str, tuple[Any, ...]] = c_dtype(lay).fields or {}
    out = {}
    for c in columns(lay):
        at = placed[c.name][1]
        for f in c.fields:
            out[f.name] = at
            at += f.count * c.element.size
    return out


def main() -> None:
    """Print the IDL of every skyflock wire type: what tests/interop/skyflock.idl holds."""
    from .messages import WIRE_TYPES

    sys.stdout.write(idl(*WIRE_TYPES, header=IDL_HEADER))


if __name__ == "__main__":
    main()
