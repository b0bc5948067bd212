"""Placeholder replaced by the interchange-format module."""

from __future__ import annotations


def from_dict(d):  # pragma: no cover - replaced
    raise NotImplementedError


def from_json(s):  # pragma: no cover - replaced
    raise NotImplementedError
