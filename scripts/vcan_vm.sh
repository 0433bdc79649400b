#!/usr/bin/env bash
# Placeholder until the CAN issue lands: runs the `socketcan`-marked tests inside a throwaway VM.
echo "vcan VM: no socketcan tests yet"
