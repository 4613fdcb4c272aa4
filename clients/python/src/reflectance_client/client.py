"""The HTTP client: one method per endpoint, NumPy in and out, problems raised."""

from __future__ import annotations

import io
import json
import os
import time
from urllib.parse import quote
from typing import Any, Mapping, Optional, Sequence, Union

import httpx
import numpy as np
import numpy.typing as npt

from . import directions as dirs
from .errors import ReflectanceError
from .results import AlbedoTable, FitResult, Lut, Table
from .retry import RetryPolicy, retry_after_seconds
from .timing import ServerTiming
from .transfer import choose, dtype_name

__version__ = "0.1.0"

NPY = "application/x-npy"
JSON = "application/json"
MERL_BINARY = "application/x-merl-binary"

Params = Mapping[str, Any]
#: A MERL ``.binary`` file: a path, its bytes, or an open binary file.
MerlSource = Union[str, "os.PathLike[str]", bytes, io.BufferedIOBase]

# The binary formats' default element type (the server's), used when `dtype` is not given so
# that the same call returns the same dtype whichever format carried it.
BINARY_DEFAULT_DTYPE = "float32"

# Headers of a binary /v1/evaluate answer → metadata keys.
_EVALUATE_HEADERS = {
    "x-model": "model",
    "x-precision": "precision",
    "x-components": "components",
    "x-channels": "channels",
    "x-reciprocal": "reciprocal",
    "x-cosine-weighted": "cosine_weighted",
    "x-directions": "directions",
    "x-sampling": "sampling",
}


def _dumps(body: Mapping[str, Any]) -> bytes:
    # allow_nan=False: a NaN or infinity is refused here with a ValueError instead of being
    # sent as the invalid JSON token `NaN`.
    return json.dumps(body, allow_nan=False, separators=(",", ":")).encode()


def _drop_none(body: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in body.items() if v is not None}


def _accuracy(accuracy: Union[int, Mapping[str, Any], None]) -> Optional[dict[str, Any]]:
    if accuracy is None:
        return None
    if isinstance(accuracy, Mapping):
        return dict(accuracy)
    return {"nodes": int(accuracy)}


def _essence(content_type: Optional[str]) -> str:
    return (content_type or "").split(";", 1)[0].strip().lower()


class Client:
    """A client of one ``reflectance`` server.

    Args:
        url: the server's base URL, e.g. ``http://127.0.0.1:8080``.
        token: sent as ``Authorization: Bearer <token>`` when given.
        timeout: seconds for connecting and for each read (or an ``httpx.Timeout``).
        retries: how many times a 503 answer (overloaded, draining) is repeated before its
            problem is raised.
        backoff: the first backoff in seconds; it doubles with every repeat. A ``Retry-After``
            header is a lower bound on every wait.
        max_retry_wait: a wait longer than this many seconds is not taken: the 503 is raised.
        transport: an ``httpx`` transport (tests, proxies); the default opens real connections.

    Every method raises :class:`ReflectanceError` for a 4xx or 5xx answer (after the retries
    for 503), with the problem's ``type``, ``title``, ``status``, ``detail`` and ``errors``.
    Network failures raise ``httpx.TransportError``. Use it as a context manager, or call
    :meth:`close`.
    """

    def __init__(
        self,
        url: str,
        token: Optional[str] = None,
        timeout: Union[float, httpx.Timeout] = 120.0,
        *,
        retries: int = 3,
        backoff: float = 0.5,
        max_retry_wait: float = 30.0,
        transport: Optional[httpx.BaseTransport] = None,
    ) -> None:
        headers = {"User-Agent": f"reflectance-client/{__version__}"}
        if token is not None:
            headers["Authorization"] = f"Bearer {token}"
        self.url = url.rstrip("/")
        self.retry = RetryPolicy(retries=retries, backoff=backoff, max_wait=max_retry_wait)
        self._http = httpx.Client(
            base_url=self.url, headers=headers, timeout=timeout, transport=transport
        )

    def close(self) -> None:
        """Closes the connection pool."""
        self._http.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- transport -----------------------------------------------------------------------------

    def _send(
        self,
        method: str,
        path: str,
        *,
        body: Optional[Mapping[str, Any]] = None,
        files: Optional[Mapping[str, Any]] = None,
        accept: str = JSON,
    ) -> httpx.Response:
        """Sends one request, repeating it on 503 per :attr:`retry`; raises on 4xx/5xx."""
        headers = {"Accept": accept}
        content = None
        if body is not None:
            content = _dumps(body)
            headers["Content-Type"] = JSON
        attempt = 0
        while True:
            response = self._http.request(
                method, path, content=content, files=files, headers=headers
            )
            if response.status_code < 400:
                return response
            if response.status_code == 503:
                wait = self.retry.wait(
                    attempt, retry_after_seconds(response.headers.get("retry-after"))
                )
                if wait is not None:
                    attempt += 1
                    time.sleep(wait)
                    continue
            raise ReflectanceError.from_response(response)

    def _post(
        self,
        path: str,
        body: Mapping[str, Any],
        accept: str,
        material: Optional[MerlSource],
    ) -> httpx.Response:
        """POSTs a JSON request, or with a material, multipart ``request`` and ``data`` parts."""
        if material is None:
            return self._send("POST", path, body=body, accept=accept)
        parts = {
            "request": (None, _dumps(body), JSON),
            "data": ("material.binary", _read_merl(material), MERL_BINARY),
        }
        return self._send("POST", path, files=parts, accept=accept)

    def _json(self, response: httpx.Response) -> Any:
        if _essence(response.headers.get("content-type")) != JSON:
            raise ReflectanceError.unexpected(
                response, f"expected JSON, got {response.headers.get('content-type')!r}"
            )
        return response.json()

    def _table_values(
        self, response: httpx.Response, dtype: str
    ) -> tuple[npt.NDArray[Any], Optional[dict[str, Any]]]:
        """The values of a table answer and, for JSON, the rest of its body."""
        kind = _essence(response.headers.get("content-type"))
        if kind == NPY:
            try:
                values = np.load(io.BytesIO(response.content), allow_pickle=False)
            except ValueError as e:
                raise ReflectanceError.unexpected(response, f"unreadable .npy answer: {e}") from e
            declared = response.headers.get("x-shape")
            if declared is not None and ",".join(map(str, values.shape)) != declared:
                raise ReflectanceError.unexpected(
                    response, f".npy shape {values.shape} but X-Shape {declared}"
                )
            if values.dtype.name != dtype:
                raise ReflectanceError.unexpected(
                    response, f".npy of {values.dtype.name}, {dtype} was asked for"
                )
            return values, None
        if kind == JSON:
            body = dict(response.json())
            flat = np.asarray(body.pop("values"), dtype=np.float64)
            values = flat.reshape(body["shape"]).astype(dtype)
            return values, body
        raise ReflectanceError.unexpected(response, f"unexpected media type {kind!r}")

    @staticmethod
    def _timing(response: httpx.Response, body: Optional[Mapping[str, Any]]) -> ServerTiming:
        header = response.headers.get("server-timing")
        if header is not None or body is None or "timing" not in body:
            return ServerTiming.parse(header)
        t = body["timing"]
        return ServerTiming({"eval": float(t["eval_ms"]), "encode": float(t["encode_ms"])})

    # -- discovery -----------------------------------------------------------------------------

    def models(self) -> list[dict[str, Any]]:
        """Every model the server has: name, title, citation, components, parameters, ..."""
        return list(self._json(self._send("GET", "/v1/models"))["models"])

    def model(self, name: str) -> dict[str, Any]:
        """One model's description (404 problem if the server has no such model)."""
        return dict(self._json(self._send("GET", f"/v1/models/{quote(name, safe='')}")))

    def version(self) -> dict[str, Any]:
        """The server's name, version, API version and model names."""
        return dict(self._json(self._send("GET", "/version")))

    def openapi(self) -> dict[str, Any]:
        """The contract the server serves (OpenAPI 3.1)."""
        return dict(self._json(self._send("GET", "/openapi.json")))

    # -- tables --------------------------------------------------------------------------------

    def evaluate(
        self,
        model: str,
        params: Optional[Params] = None,
        *,
        wi: Optional[npt.ArrayLike] = None,
        wo: Optional[npt.ArrayLike] = None,
        directions: Union[dirs.Directions, str, None] = None,
        components: Optional[Sequence[str]] = None,
        cosine_weighted: Optional[bool] = None,
        precision: Optional[str] = None,
        dtype: Any = None,
        transfer: str = "auto",
        material: Optional[MerlSource] = None,
        extra: Optional[Params] = None,
    ) -> Table:
        """Evaluates a BRDF, f(wi, wo) in 1/sr (times cos θi with ``cosine_weighted``).

        Args:
            model: a model name (see :meth:`models`).
            params: parameters; those left out take the model's defaults. rgb parameters take
                a number or ``[r, g, b]``.
            wi, wo: direction pairs as arrays of shape [n, 3] (towards the light, towards the
                viewer; unit vectors). Or give ``directions`` instead.
            directions: a direction set from :mod:`reflectance_client.directions`
                (``grid``, ``isotropic_grid``, ``rusinkiewicz``, ``angle_pairs``, ``merl()``),
                a dict in the contract's form, or the name ``"merl"``.
            components: the terms to sum (default: all the model has).
            cosine_weighted: multiply by cos θi.
            precision: ``"reference"`` (f64, the server's default) or ``"fast"`` (f32).
            dtype: element type of the values: ``float32`` (default), ``float64``, ``float16``.
            transfer: ``"auto"`` (``.npy`` unless JSON is smaller), ``"npy"`` or ``"json"``.
            material: with ``model="measured"``, the MERL ``.binary`` material (a path, bytes
                or an open binary file), sent as the multipart ``data`` part. Directions in
                unmeasured bins are 0 in JSON answers (listed in ``metadata["unmeasured"]``) and
                -1 in ``.npy`` ones (counted in ``metadata["unmeasured_count"]``).
            extra: further request members, sent as they are.

        Returns:
            A :class:`Table` whose values have the direction set's shape plus 3 channels.
        """
        d = dirs.resolve(directions, wi, wo)
        dtype_out = dtype_name(dtype) or BINARY_DEFAULT_DTYPE
        body = _drop_none(
            {
                "model": model,
                "params": dict(params) if params is not None else None,
                "directions": d,
                "components": list(components) if components is not None else None,
                "cosine_weighted": cosine_weighted,
                "precision": precision,
                # Always named, so that JSON and .npy answers are rounded alike.
                "dtype": dtype_out,
            }
        )
        body.update(extra or {})
        fmt = choose(transfer, dirs.count(d) * 3, dtype_out)
        response = self._post("/v1/evaluate", body, NPY if fmt == "npy" else JSON, material)
        values, json_meta = self._table_values(response, dtype_out)
        if json_meta is not None:
            meta = {k: v for k, v in json_meta.items() if k != "timing"}
        else:
            meta = self._evaluate_header_metadata(response.headers)
        meta["shape"] = list(values.shape)
        meta["dtype"] = values.dtype.name
        return Table(values, meta, self._timing(response, json_meta), fmt, response.headers)

    @staticmethod
    def _evaluate_header_metadata(headers: httpx.Headers) -> dict[str, Any]:
        meta: dict[str, Any] = {}
        for header, key in _EVALUATE_HEADERS.items():
            value = headers.get(header)
            if value is None:
                continue
            if key in ("components", "channels"):
                meta[key] = value.split(",") if value else []
            elif key in ("reciprocal", "cosine_weighted"):
                meta[key] = value == "true"
            else:
                meta[key] = value
        if "x-unmeasured" in headers:
            meta["unmeasured_count"] = int(headers["x-unmeasured"])
        return meta

    def albedo(
        self,
        model: str,
        params: Optional[Params] = None,
        *,
        theta_o: dirs.AxisLike,
        phi_o: Optional[dirs.AxisLike] = None,
        components: Optional[Sequence[str]] = None,
        accuracy: Union[int, Mapping[str, Any], None] = None,
        integrate_over: Optional[str] = None,
        dtype: Any = None,
        errors: bool = False,
        transfer: str = "auto",
        material: Optional[MerlSource] = None,
        extra: Optional[Params] = None,
    ) -> AlbedoTable:
        """Directional albedo E(θo) = ∫ f(wi, wo) cos θi dωi, with error estimates.

        Args:
            model, params, components: as for :meth:`evaluate`.
            theta_o: the view angles: ``axis(start, stop, count)``, values, or a number.
            phi_o: view azimuths (anisotropic models); the answer then has shape
                [n_theta, n_phi, 3].
            accuracy: radial Gauss-Legendre nodes (an int), or the contract's object
                (``{"nodes": n, "azimuthal_nodes": m}`` or ``{"tolerance": t}``).
            integrate_over: ``"wi"`` (default, E(wo)) or ``"wo"``.
            dtype: ``float32`` (default) or ``float16``.
            errors: also return the error estimate of every value; only JSON answers carry
                them, so this sends for JSON whatever ``transfer`` says.
            transfer: as for :meth:`evaluate`.
            material: with ``model="measured"``, the MERL material (as for :meth:`evaluate`);
                its albedo covers the measured bins only, and the JSON answer's
                ``metadata["unmeasured_share"]`` gives each point's share of unmeasured weight.
            extra: further request members.
        """
        theta_axis = dirs.to_axis(theta_o)
        phi_axis = dirs.to_axis(phi_o) if phi_o is not None else None
        dtype_out = dtype_name(dtype) or BINARY_DEFAULT_DTYPE
        body = _drop_none(
            {
                "model": model,
                "params": dict(params) if params is not None else None,
                "components": list(components) if components is not None else None,
                "theta_o": theta_axis,
                "phi_o": phi_axis,
                "accuracy": _accuracy(accuracy),
                "integrate_over": integrate_over,
                "dtype": dtype_out,
            }
        )
        body.update(extra or {})
        n_values = (
            dirs.axis_length(theta_axis) * (dirs.axis_length(phi_axis) if phi_axis else 1) * 3
        )
        fmt = "json" if errors else choose(transfer, n_values, dtype_out)
        response = self._post("/v1/albedo", body, NPY if fmt == "npy" else JSON, material)
        values, json_meta = self._table_values(response, dtype_out)
        error_values: Optional[npt.NDArray[np.float64]] = None
        if json_meta is not None:
            meta = {k: v for k, v in json_meta.items() if k not in ("timing", "errors")}
            if errors:
                error_values = np.asarray(json_meta["errors"], dtype=np.float64).reshape(
                    values.shape
                )
        else:
            meta = json.loads(response.headers.get("x-albedo-metadata", "{}"))
        meta["shape"] = list(values.shape)
        meta["dtype"] = values.dtype.name
        return AlbedoTable(
            values, meta, self._timing(response, json_meta), fmt, response.headers, error_values
        )

    def lut(
        self,
        kind: str = "dfg",
        model: str = "cook_torrance",
        params: Optional[Params] = None,
        *,
        size: Union[int, Sequence[int], None] = None,
        layout: Optional[str] = None,
        diffuse: Optional[bool] = None,
        texel: Optional[str] = None,
        roughness: Optional[Mapping[str, Any]] = None,
        channel: Optional[str] = None,
        dtype: Any = None,
        accuracy: Union[int, Mapping[str, Any], None] = None,
        mu_nodes: Optional[int] = None,
        transfer: str = "auto",
        extra: Optional[Params] = None,
    ) -> Lut:
        """A lookup table for renderers (``formats.md`` §3).

        Args:
            kind: ``"dfg"`` (split-sum scale and bias), ``"albedo"`` (E(μ, r)) or
                ``"albedo_average"`` (E_avg(r)).
            model: ``cook_torrance``, ``bagher_sgd``, ``low_microfacet`` or ``guo_retro``.
            params: the model's other parameters.
            size: ``N`` or ``[W, H]`` (μ columns, roughness rows).
            layout: ``"scale_bias"`` or ``"filament_multiscatter"`` (dfg).
            diffuse: add the diffuse albedo as a third channel (dfg).
            texel: ``"center"`` (default) or ``"node"``.
            roughness: ``{"param", "mapping": direct|perceptual|log, "range": [lo, hi]}``.
            channel: the colour channel rgb parameters are taken from.
            dtype: ``float32`` (default) or ``float16``.
            accuracy: nodes (an int) or the contract's object.
            mu_nodes: albedo_average only: nodes in μ.
            transfer: as for :meth:`evaluate`. Per-row parameter values (``axes[1].values``)
                are only in JSON answers.
            extra: further request members.

        Returns:
            A :class:`Lut` of shape [H, W, C] (row 0 = smallest roughness) or [N].
        """
        size_list = (
            [int(size)] if isinstance(size, int) else (list(size) if size is not None else None)
        )
        dtype_out = dtype_name(dtype) or BINARY_DEFAULT_DTYPE
        body = _drop_none(
            {
                "kind": kind,
                "model": model,
                "params": dict(params) if params is not None else None,
                "size": size_list,
                "layout": layout,
                "diffuse": diffuse,
                "texel": texel,
                "roughness": dict(roughness) if roughness is not None else None,
                "channel": channel,
                "dtype": dtype_out,
                "accuracy": _accuracy(accuracy),
                "mu_nodes": mu_nodes,
            }
        )
        body.update(extra or {})
        fmt = choose(transfer, _lut_values(kind, size_list, bool(diffuse)), dtype_out)
        response = self._send("POST", "/v1/lut", body=body, accept=NPY if fmt == "npy" else JSON)
        values, json_meta = self._table_values(response, dtype_out)
        if json_meta is not None:
            meta = {k: v for k, v in json_meta.items() if k != "timing"}
        else:
            meta = json.loads(response.headers.get("x-lut-metadata", "{}"))
        meta["shape"] = list(values.shape)
        meta["dtype"] = values.dtype.name
        return Lut(values, meta, self._timing(response, json_meta), fmt, response.headers)

    def merl_file(
        self,
        model: str,
        params: Optional[Params] = None,
        *,
        components: Optional[Sequence[str]] = None,
        precision: Optional[str] = None,
        path: Union[str, "os.PathLike[str]", None] = None,
    ) -> bytes:
        """A model's table as a MERL ``.binary`` file (34,992,012 bytes; ``formats.md`` §1).

        Returns the file's bytes, and also writes them to ``path`` when given.
        """
        body = _drop_none(
            {
                "model": model,
                "params": dict(params) if params is not None else None,
                "directions": dirs.merl(),
                "components": list(components) if components is not None else None,
                "precision": precision,
            }
        )
        response = self._send("POST", "/v1/evaluate", body=body, accept=MERL_BINARY)
        if _essence(response.headers.get("content-type")) != MERL_BINARY:
            raise ReflectanceError.unexpected(
                response, f"expected a MERL file, got {response.headers.get('content-type')!r}"
            )
        if path is not None:
            with open(path, "wb") as f:
                f.write(response.content)
        return response.content

    # -- fitting -------------------------------------------------------------------------------

    def fit(
        self,
        models: Union[str, Sequence[Union[str, Mapping[str, Any]]]],
        *,
        merl: Optional[MerlSource] = None,
        values: Optional[npt.ArrayLike] = None,
        wi: Optional[npt.ArrayLike] = None,
        wo: Optional[npt.ArrayLike] = None,
        directions: Union[dirs.Directions, str, None] = None,
        weights: Optional[npt.ArrayLike] = None,
        metric: Optional[str] = None,
        samples: Union[int, str, None] = None,
        seed: Optional[int] = None,
        tolerance: Optional[float] = None,
        precision: Optional[str] = None,
        transfer: str = "auto",
        extra: Optional[Params] = None,
    ) -> FitResult:
        """Fits models to measured data (``POST /v1/fit``).

        Give the data either as a MERL ``.binary`` file (``merl``: a path, bytes or an open
        binary file; sent as the multipart ``data`` part), or as ``values`` of shape [n, 3]
        (or the direction set's shape + [3]) with their directions (``wi`` + ``wo`` arrays or
        ``directions``). Arrays go as an ``.npy`` ``data`` part, or inline in the JSON body
        when that is smaller (``transfer="json"`` forces inline, ``"npy"`` the file).

        Args:
            models: names, objects ``{"model", "fixed": {...}, "start": {...}}``, or ``"all"``.
            weights: one weight per measurement.
            metric: ``e2`` (default), ``e1`` or ``rel_rms``.
            samples: measurements the optimiser sees, or ``"all"``.
            seed: seed of the stratified subsample.
            tolerance: the largest acceptable error; the answer then recommends a model.
            precision: arithmetic while fitting (``fast`` or ``reference``).
            extra: further request members.
        """
        request = _drop_none(
            {
                "models": models if isinstance(models, str) else list(models),
                "metric": metric,
                "samples": samples,
                "seed": seed,
                "tolerance": tolerance,
                "precision": precision,
            }
        )
        request.update(extra or {})
        files: Optional[dict[str, Any]] = None
        weight_list = (
            np.asarray(weights, dtype=np.float64).ravel().tolist() if weights is not None else None
        )
        if merl is not None:
            if values is not None or wi is not None or directions is not None:
                raise ValueError("give either merl, or values with their directions")
            request["data"] = _drop_none({"format": "merl", "weights": weight_list})
            files = {"data": ("data.binary", _read_merl(merl), MERL_BINARY)}
        elif values is not None:
            d = dirs.resolve(directions, wi, wo)
            array = np.asarray(values)
            if array.dtype not in (np.float32, np.float64):
                array = array.astype(np.float64)
            if array.shape[-1:] != (3,) or array.size != dirs.count(d) * 3:
                raise ValueError(
                    f"values must have shape [n, 3] or {list(dirs.shape(d)) + [3]}, got {list(array.shape)}"
                )
            inline = _drop_none(
                {"directions": d, "values": array.reshape(-1, 3).tolist(), "weights": weight_list}
            )
            npy_data = _drop_none({"format": "npy", "directions": d, "weights": weight_list})
            npy_bytes = _npy_bytes(array)
            if transfer not in ("auto", "npy", "json"):
                raise ValueError(f"transfer is one of auto, npy, json, got {transfer!r}")
            if transfer == "auto":
                # Both encodings are known here, so compare them exactly (directions and the
                # rest of the request are common to both; the multipart framing is ~300 bytes).
                inline_size = len(_dumps({"values": inline["values"]}))
                transfer = "json" if inline_size < len(npy_bytes) + 300 else "npy"
            if transfer == "json":
                request["data"] = inline
            else:
                request["data"] = npy_data
                files = {"data": ("data.npy", npy_bytes, NPY)}
        else:
            raise ValueError("no data: give merl, or values with their directions")

        if files is None:
            response = self._send("POST", "/v1/fit", body=request)
        else:
            parts = {"request": (None, _dumps(request), JSON), **files}
            response = self._send("POST", "/v1/fit", files=parts)
        answer = self._json(response)
        return FitResult(
            metric=str(answer.get("metric", "")),
            data=dict(answer.get("data") or {}),
            fits=list(answer.get("fits") or []),
            pareto=list(answer.get("pareto") or []),
            recommendation=answer.get("recommendation"),
            body=dict(answer),
            timing=self._timing(response, answer),
            headers=response.headers,
        )


def _lut_values(kind: str, size: Optional[list[int]], diffuse: bool) -> int:
    """How many values a /v1/lut answer holds (defaults per kind as the contract states)."""
    if kind == "albedo_average":
        return size[0] if size else 32
    default = 128 if kind == "dfg" else 32
    w, h = (size * 2)[:2] if size else (default, default)
    channels = (3 if diffuse else 2) if kind == "dfg" else 1
    return int(w) * int(h) * channels


def _npy_bytes(array: npt.NDArray[Any]) -> bytes:
    buffer = io.BytesIO()
    np.save(
        buffer, np.ascontiguousarray(array, dtype=array.dtype.newbyteorder("<")), allow_pickle=False
    )
    return buffer.getvalue()


def _read_merl(source: MerlSource) -> bytes:
    if isinstance(source, bytes):
        return source
    if isinstance(source, io.BufferedIOBase):
        return source.read()
    with open(source, "rb") as f:
        return f.read()
