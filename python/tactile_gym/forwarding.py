"""Read-only attributes that show what a held object says, without a property per name."""

from __future__ import annotations

from typing import Any, Generic, TypeVar, overload

__all__ = ["Forwarded"]

T = TypeVar("T")


class Forwarded(Generic[T]):
    """``obs_mode = Forwarded[str]("params")`` makes ``self.obs_mode`` read
    ``self.params.obs_mode``: one line instead of a property, and the value cannot drift from
    the object that holds it. Assigning to it is an ``AttributeError``, as for a property."""

    def __init__(self, holder: str) -> None:
        self._holder = holder
        self._name = ""

    def __set_name__(self, owner: type, name: str) -> None:
        self._name = name

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> Forwarded[T]: ...
    @overload
    def __get__(self, obj: object, owner: type | None = None) -> T: ...
    def __get__(self, obj: object | None, owner: type | None = None) -> Any:
        if obj is None:
            return self
        return getattr(getattr(obj, self._holder), self._name)

    def __set__(self, obj: object, value: Any) -> None:
        raise AttributeError(f"{self._name} is read-only (it is {self._holder}.{self._name})")
