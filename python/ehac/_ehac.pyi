"""Type stubs of the native module `ehac._ehac` (the Rust half of the package)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

Value = Union[float, str]

class Error(Exception):
    """Any failure of ehac; the message is the rendered diagnostic."""

    codes: List[str]

class CompileError(Error): ...

class SimulationError(Error):
    run: int

class StudyError(Error): ...

class Options:
    def __init__(
        self,
        *,
        start: Optional[float] = None,
        stop: Optional[float] = None,
        interval: Optional[float] = None,
        tolerance: Optional[float] = None,
        outputs: Sequence[str] = (),
        atol: Optional[float] = None,
        times: Optional[Sequence[float]] = None,
        solver: Optional[str] = None,
        step: Optional[float] = None,
    ) -> None: ...

class Model:
    @property
    def name(self) -> str: ...
    @property
    def warnings(self) -> str: ...
    @property
    def is_native(self) -> bool: ...
    @property
    def variables(self) -> List[str]: ...
    @property
    def units(self) -> List[Tuple[str, str]]: ...
    def parameters(self) -> List[Tuple[str, float]]: ...
    def settable(self) -> List[str]: ...
    def get(self, name: str) -> float: ...
    def set(self, name: str, value: Value) -> None: ...
    def reset(self) -> None: ...
    def copy(self) -> Model: ...
    def simulate(self, options: Options) -> Result: ...
    def sweep(
        self,
        runs: Sequence[Sequence[Tuple[str, Value]]],
        options: Options,
        threads: Optional[int] = None,
        keep_errors: bool = False,
    ) -> List[Union[Result, SimulationError]]: ...

class Result:
    @staticmethod
    def from_samples(model: Model, names: List[str], units: List[str], data: bytes, events: int) -> Result: ...
    @property
    def names(self) -> List[str]: ...
    @property
    def units(self) -> List[str]: ...
    @property
    def events(self) -> int: ...
    def stats(self) -> Dict[str, int]: ...
    def data(self) -> bytes: ...
    def write(self, path: Union[str, PathLike]) -> None: ...
    def metrics(
        self, output: str, step: Tuple[float, float, float], control: Optional[str] = None, band: float = 0.02
    ) -> List[Tuple[str, float]]: ...

def compile(
    path: Union[str, PathLike], *, model: Optional[str] = None, libraries: Sequence[str] = (), interpreter: bool = False
) -> Model: ...
def compile_string(
    text: str,
    *,
    name: str = "<string>",
    model: Optional[str] = None,
    libraries: Sequence[str] = (),
    interpreter: bool = False,
) -> Model: ...
def optimize(
    study: Union[str, PathLike],
    *,
    threads: Optional[int] = None,
    resume: bool = False,
    output: Optional[str] = None,
    progress: bool = False,
    batch: Optional[Callable[[Dict[str, Any], List[List[float]]], List[Optional[Tuple[List[str], List[str], bytes, int]]]]] = None,
) -> Dict[str, Any]: ...
def compilations() -> int: ...
