"""Transcription: a Problem -> an NLP by trapezoidal direct collocation."""
from .collocation import Transcription
from .nlp import NLP

__all__ = ["NLP", "Transcription"]
