"""HumanMAC (ICCV 2023) training, evaluation and ONNX export for the web app.

Modules: ``config`` (dataclass presets), ``data`` (the paper's protocol),
``model`` (TransLinear), ``diffusion`` (schedule, DCT, masked samplers),
``train``, ``evaluate``, ``onnx_export``, ``fixtures``.
"""
