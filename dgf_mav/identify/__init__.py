"""Vehicle identification: fly an excitation script, record it, fit the velocity-response model.

``script`` says what to send, ``flyer`` flies it over MAVLink, ``record`` keeps what happened,
``model``/``fit`` turn it into parameters, ``steps`` into step figures, ``profile`` into the
YAML file missions, the predictor and the mock read.
"""
