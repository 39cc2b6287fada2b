"""One schema mechanism for parameters: a frozen dataclass whose fields carry unit, rule and
range, written once and read by the YAML loader, the ROS declaration and the docs.

A field is made with :func:`setting`; :func:`parameter_specs` flattens a (nested) schema
into the dotted names ROS 2 uses (``arm_a.link2.mass``); :func:`build` and :func:`from_flat`
make an instance from a nested or a flat dict, refusing an unknown name at every level and
naming the first broken rule. Constructing the dataclass validates it (call
:func:`validate` in ``__post_init__``), so an instance is never partly valid.

No ROS import: nodes/parameters.py turns a ParameterSpec into a ParameterDescriptor.
"""

import array
import dataclasses
import difflib
import math
import numbers
from dataclasses import dataclass
from typing import Any
from collections.abc import Mapping, Sequence

from isoglide_ros.errors import ParameterError

# what an array parameter may arrive as: YAML lists, ROS messages' array.array, tuples
SEQUENCES = (list, tuple, array.array)
# rule -> the constraint as a descriptor and the docs say it
RULE_TEXT = {'positive': '> 0', 'nonnegative': '>= 0', 'finite': 'finite',
             'com': 'within [0, length] of its link', 'elbow': '-1 or 1',
             'names': 'distinct, non-empty', 'fraction': 'in (0, 1)', 'range': '',
             'choice': '', 'flag': 'true or false', 'integer': 'an integer',
             'triples': 'a multiple of 3 numbers'}


def setting(default: Any, unit: str, description: str, rule: str = 'finite', *,
            size: int | None = None, limits: tuple | None = None,
            choices: Sequence[str] | None = None, read_only: bool = False,
            zero_or_at_least: float | None = None) -> Any:
    """A schema field.

    Args:
        default: its value in the default instance (a list or tuple for an array).
        unit: SI unit, '-' for none.
        description: what it is, for the descriptor and the docs.
        rule: one of RULE_TEXT: 'range' checks `limits` (inclusive), 'choice' `choices`.
        size: the length of an array field (None: a scalar, or any length for 'triples').
        limits: (low, high): the range of a 'range' field, advisory on others (the ROS
            descriptor shows it, rclpy enforces it on a set).
        choices: the values of a 'choice' field.
        read_only: fixed once the node runs.
        zero_or_at_least: a 'range' field that is either 0 (off) or at least this.
    """
    meta = {'unit': unit, 'description': description, 'rule': rule, 'size': size,
            'limits': limits, 'choices': tuple(choices) if choices else None,
            'read_only': read_only, 'zero_or_at_least': zero_or_at_least}
    if rule not in RULE_TEXT:
        raise ValueError(f'unknown rule {rule!r}')
    if isinstance(default, (tuple, list)):
        return dataclasses.field(default=tuple(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


@dataclass(frozen=True)
class ParameterSpec:
    """One leaf of a schema, named as ROS 2 names it."""

    name: str
    default: Any
    unit: str
    description: str
    rule: str
    size: int | None
    limits: tuple | None
    choices: tuple | None = None
    read_only: bool = False
    zero_or_at_least: float | None = None

    def get(self, instance: Any) -> Any:
        """This parameter's value in an instance (a tuple becomes a list, as ROS has it)."""
        value = instance
        for key in self.name.split('.'):
            value = getattr(value, key)
        return list(value) if isinstance(value, tuple) else value

    @property
    def constraint(self) -> str:
        """The rule in words (descriptor's additional_constraints, the docs' column)."""
        words = []
        if self.size is not None:
            words.append(f'array of {self.size}')
        if self.rule == 'choice':
            words.append('one of ' + ', '.join(self.choices or ()))
        elif self.rule == 'range' and self.limits is not None:
            low, high = self.limits
            if self.zero_or_at_least is not None:
                words.append(f'0 (off) or from {self.zero_or_at_least:g} to {high:g}')
            else:
                words.append(f'from {low:g} to {high:g}')
        elif RULE_TEXT[self.rule]:
            words.append(RULE_TEXT[self.rule])
        return ', '.join(words)


def parameter_specs(cls: type, prefix: str = '', instance: Any = None) -> list:
    """Every leaf parameter of schema `cls`, with its default in the default instance."""
    instance = cls() if instance is None else instance
    specs = []
    for f in dataclasses.fields(cls):
        value = getattr(instance, f.name)
        if dataclasses.is_dataclass(value):
            specs += parameter_specs(type(value), prefix + f.name + '.', value)
        else:
            meta = f.metadata
            default = list(value) if isinstance(value, tuple) else value
            specs.append(ParameterSpec(prefix + f.name, default, meta['unit'],
                                       meta['description'], meta['rule'], meta['size'],
                                       meta['limits'], meta.get('choices'),
                                       meta.get('read_only', False),
                                       meta.get('zero_or_at_least')))
    return specs


def merge(base: Mapping, overlay: Mapping) -> dict:
    """`base` with `overlay` laid over it, nested mappings merged key by key."""
    merged = dict(base)
    for key, value in overlay.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def nested(flat: Mapping[str, Any]) -> dict:
    """Dotted names as nested dicts: {'arm_a.slider_mass': 1} -> {'arm_a': {...: 1}}."""
    out: dict = {}
    for name, value in flat.items():
        node = out
        *path, leaf = name.split('.')
        for key in path:
            node = node.setdefault(key, {})
        node[leaf] = value
    return out


def unknown_name(name: str, known: Sequence[str]) -> str:
    """'<name>: unknown parameter' with the closest known names, for a refusal."""
    close = difflib.get_close_matches(name, known, n=1, cutoff=0.75)
    hint = f' (did you mean {close[0]}?)' if close else ''
    return f'{name}: unknown parameter{hint}'


def build(cls: type, values: Mapping, prefix: str = '', strict: bool = True) -> Any:
    """An instance of schema `cls` from a nested dict; names missing keep their defaults.

    Args:
        strict: refuse names that are not in the schema at this level (inside a section
            they always are: a typo must not pass silently).

    Raises:
        ParameterError: naming the first unknown name, wrong type or broken rule.
    """
    if not isinstance(values, Mapping):
        raise ParameterError(f'{prefix.rstrip(".") or "parameters"}: expected a mapping, '
                             f'got {values!r}')
    fields = {f.name: f for f in dataclasses.fields(cls)}
    if strict or prefix:
        unknown = sorted(set(values) - set(fields))
        if unknown:
            raise ParameterError(unknown_name(prefix + unknown[0], [
                prefix + name for name in fields]) + f' (expected one of '
                f'{", ".join(sorted(fields))})')
    defaults = cls()
    kwargs = {}
    for name, f in fields.items():
        default = getattr(defaults, name)
        if name not in values:
            kwargs[name] = default
        elif dataclasses.is_dataclass(default):
            section = values[name]
            if not isinstance(section, Mapping):
                raise ParameterError(f'{prefix}{name}: expected a mapping, got {section!r}')
            # start from this section's own default (the arms differ by their elbow)
            own_default = dataclasses.asdict(default)  # type: ignore[arg-type]
            kwargs[name] = build(type(default), merge(own_default, section),
                                 prefix + name + '.')
        else:
            kwargs[name] = coerce(prefix + name, values[name], f.metadata, default)
    check_fields(cls, kwargs, prefix)
    return cls(**kwargs)


def from_flat(cls: type, values: Mapping[str, Any], strict: bool = True) -> Any:
    """An instance of `cls` from dotted names, as ROS stores them."""
    return build(cls, nested(values), strict=strict)


def coerce(name: str, value: Any, meta: Mapping, default: Any = None) -> Any:
    """A YAML/ROS value as the schema's type, or ParameterError naming the parameter: an
    integer stands for a float, a list for a tuple."""
    size, rule = meta['size'], meta['rule']
    if rule in ('names',) or (rule == 'choice' and isinstance(default, str)):
        if rule == 'names':
            if (not isinstance(value, SEQUENCES) or len(value) != size
                    or not all(isinstance(v, str) for v in value)):
                raise ParameterError(f'{name}: expected {size} strings, got {value!r}')
            return tuple(value)
        if not isinstance(value, str):
            raise ParameterError(f'{name}: expected a string, got {value!r}')
        return value
    if rule == 'flag':
        if not isinstance(value, bool):
            raise ParameterError(f'{name}: expected true or false, got {value!r}')
        return value
    if size is not None or rule == 'triples':
        if not isinstance(value, SEQUENCES) or (size is not None and len(value) != size):
            what = f'an array of {size} numbers' if size else 'an array of numbers'
            raise ParameterError(f'{name}: expected {what}, got {_shown(value)}')
        return tuple(number(name, v) for v in value)
    if rule == 'elbow':
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or value not in (-1, 1):
            raise ParameterError(f'{name}: elbow must be -1 or 1, got {value!r}')
        return int(float(value))
    if rule == 'integer':
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ParameterError(f'{name}: expected an integer, got {value!r}')
        return int(value)
    return number(name, value)


def number(name: str, value: Any) -> float:
    """`value` as a float; ParameterError for a bool, a string or anything not a number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f'{name}: expected a number, got {value!r}')
    return float(value)


def _shown(value: Any) -> str:
    """A value as the user wrote it: an array as a list."""
    return repr(list(value)) if isinstance(value, (array.array, tuple)) else repr(value)


def validate(obj: Any) -> None:
    """Check a schema instance on construction (call from ``__post_init__``); its names
    read ``LinkParams.mass`` here, built from a file or ROS parameters the dotted names."""
    values = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    check_fields(type(obj), values, type(obj).__name__ + '.')


def check_fields(cls: type, values: Mapping[str, Any], prefix: str) -> None:
    """Raise ParameterError naming the first field of `values` whose rule breaks."""
    for f in dataclasses.fields(cls):
        if 'rule' not in f.metadata:
            continue
        value = values[f.name]
        reason = broken_rule(f.metadata, value, values)
        if reason:
            raise ParameterError(f'{prefix}{f.name}: {reason}, got {_shown(value)}')


def broken_rule(meta: Mapping, value: Any, values: Mapping[str, Any]) -> str | None:
    """Why `value` breaks its field's rule, or None."""
    rule, size = meta['rule'], meta['size']
    if rule == 'names':
        if len(value) != size or len(set(value)) != size or not all(value):
            return f'expected {size} distinct non-empty names'
        return None
    if rule == 'choice':
        choices = meta['choices']
        return None if value in choices else f'must be one of {", ".join(choices)}'
    if rule == 'flag':
        return None if isinstance(value, bool) else 'must be true or false'
    if rule == 'elbow':
        return None if value in (-1, 1) and not isinstance(value, bool) else \
            'elbow must be -1 or 1'
    items = value if (size is not None or rule == 'triples') else (value,)
    if size is not None and len(items) != size:
        return f'expected an array of {size} numbers'
    if rule == 'triples' and len(items) % 3:
        return f'expected a multiple of 3 numbers (one triple per goal), got {len(items)}'
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
               for v in items):
        return 'must be finite (no NaN or inf)'
    check = _NUMBER_RULES.get(rule)
    if check is not None:
        for v in items:
            reason = check(v, meta, values)
            if reason:
                return reason if items is not value else f'every value {reason}'
    return None


def _in_range(value: float, meta: Mapping, values: Mapping) -> str | None:
    low, high = meta['limits']
    floor = meta.get('zero_or_at_least')
    if floor is not None:
        if value != 0 and not floor <= value <= high:
            return f'must be 0 (off) or from {floor:g} to {high:g}'
        return None
    return None if low <= value <= high else f'must be from {low:g} to {high:g}'


_NUMBER_RULES: dict = {
    'positive': lambda v, m, vs: None if v > 0 else 'must be > 0',
    'nonnegative': lambda v, m, vs: None if v >= 0 else 'must be >= 0',
    'fraction': lambda v, m, vs: None if 0 < v < 1 else 'must be in (0, 1)',
    'com': lambda v, m, vs: None if 0 <= v <= vs['length'] else
    f'centre of mass must lie on the link, in [0, length = {vs["length"]}]',
    'range': _in_range,
    'integer': lambda v, m, vs: _in_range(v, m, vs) if m['limits'] else None,
}

__all__ = ['ParameterSpec', 'RULE_TEXT', 'SEQUENCES', 'build', 'broken_rule', 'check_fields',
           'coerce', 'from_flat', 'merge', 'nested', 'number', 'parameter_specs',
           'setting', 'unknown_name', 'validate']
