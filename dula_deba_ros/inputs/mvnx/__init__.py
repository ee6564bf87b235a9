"""Xsens MVNX recordings: the XML reader, the byte scanner and the mapping."""
