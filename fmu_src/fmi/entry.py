"""The entry module pythonfmu loads, and the build id that names an FMU's code.

pythonfmu imports the entry module by the model's name, a name every FMU of that model shares
within one process: the first FMU's module (and class) then serves all of them, and pythonfmu runs
the module's text again at each instantiation. So the entry class only dispatches: an instance
loads the code of the FMU whose resources folder it is given, as a package named after that
code's build id, and runs that -- each FMU runs the code it carries, whatever the process
imported before (another frogslider_core, another build of this FMU). The dispatch protocol
(``PROTOCOL``) must stay stable across builds: an older build's entry class may be the one
pythonfmu keeps.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

PROTOCOL = 2
INFO_FILE = "frogslider_fmu.json"   # in resources/: {"model", "build", "package"}
PACKAGE = "frogslider_fmu"          # resources/frogslider_fmu/: fmi/, <model>/, frogslider_core/

TEMPLATE = '''"""pythonfmu's entry module of the {model} FMU (written by build_fmu.py from
fmu_src/fmi/entry.py). It only dispatches: each instance runs the code of its own FMU (see there).
pythonfmu runs this text again at every instantiation, in the first such module's namespace: then
only the first line's branch runs, and binds the one class again (nothing new is created)."""
if getattr(globals().get("{model}"), "_protocol", None) == {protocol}:
    {model} = globals()["{model}"]
    # pythonfmu 0.7 releases a reference to this namespace that it never took, once per
    # instantiation: take one for it (8 bytes), or the namespace is freed under the class
    {model}._namespace_refs.append(globals())
else:
    import sys as _sys

    from pythonfmu import Fmi2Slave as _Fmi2Slave

    def _implementation(kwargs):
        """The slave class of the FMU whose resources these are (its package loaded once)."""
        import importlib.util as util
        import json
        from pathlib import Path
        folder = Path(kwargs["resources"])
        info = json.loads((folder / "{info}").read_text())
        name = "_frogslider_fmu_" + info["build"]
        pkg = _sys.modules.get(name)
        if pkg is None:
            init = folder / info["package"] / "__init__.py"
            spec = util.spec_from_file_location(name, init,
                                                submodule_search_locations=[str(init.parent)])
            pkg = util.module_from_spec(spec)
            _sys.modules[name] = pkg
            try:
                spec.loader.exec_module(pkg)
            except BaseException:
                del _sys.modules[name]
                raise
        if kwargs.get("instance_name") != "dummyInstance":  # (the builder removes its own entry)
            # pythonfmu adds the resources folder to sys.path at every instantiation
            while str(folder) in _sys.path:
                _sys.path.remove(str(folder))
        return pkg.slave_class(info)

    def _decode(data):
        """A serialized FMU state, decoded by the code of the build that wrote it (never
        raises: an exception here would be fmi2Fatal)."""
        try:
            head = bytes(data[:200]).split(b"\\n", 2)
            build = head[1].decode("ascii", "replace") if len(head) > 2 else ""
            pkg = _sys.modules.get("_frogslider_fmu_" + build)
            if pkg is None:
                return {model}._Rejected("fmi2DeSerializeFMUstate: not a state of an FMU loaded "
                                         "in this process (another build or version, or damaged "
                                         "bytes)")
            return pkg.decode_state(data)
        except BaseException as e:  # noqa: BLE001
            return {model}._Rejected(f"fmi2DeSerializeFMUstate: damaged state "
                                     f"({{type(e).__name__}})")

    class {model}(_Fmi2Slave):
        _protocol = {protocol}
        _namespace_refs = []  # see the module docstring

        def __new__(cls, **kwargs):
            return _implementation(kwargs)(**kwargs)

        def do_step(self, current_time, step_size):  # never runs: __new__ returns the model
            return False

        @staticmethod
        def _fmu_state_to_bytes(state):
            # never raises (fmi2Fatal), always bytes (pythonfmu takes PyBytes_Size unchecked);
            # a state that cannot be written serializes as rejected: 0x00 + the reason
            try:
                data = state.to_bytes()
                if type(data) is bytes and data:
                    return data
                why = f"the state serialized to {{type(data).__name__}}"
            except BaseException as e:  # noqa: BLE001
                why = f"{{type(e).__name__}}"
            return b"\\x00fmi2SerializeFMUstate: the state could not be serialized (" + \\
                why.encode("ascii", "replace") + b")"

        @staticmethod
        def _fmu_state_from_bytes(data):
            return _decode(data)

        class _Rejected:
            def __init__(self, reason):
                self.reason = reason

            def to_bytes(self):
                return b"\\x00" + self.reason.encode("utf-8", "replace")
'''


def entry_module(model: str) -> str:
    return TEMPLATE.format(model=model, protocol=PROTOCOL, info=INFO_FILE)


def build_id(folder: Path) -> str:
    """A hash of every file under ``folder`` (paths and bytes): the identity of an FMU's code."""
    h = hashlib.sha256()
    for f in sorted(p for p in Path(folder).rglob("*") if p.is_file() and
                    "__pycache__" not in p.parts):
        h.update(f.relative_to(folder).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]
