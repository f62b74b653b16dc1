#!/usr/bin/env python3
"""Writes a splatrel `table:FILE` text-embedding table with jina-embeddings-v3 (optional; not run in CI).

    pip install sentence-transformers   # and have the model (downloads from Hugging Face on first use)
    splatrel supervise DATA               # with the default hash encoder: writes DATA/relations/phrases.txt
    python3 tools/write_embedding_table.py DATA/relations/phrases.txt -o table.jsonl

Input: one phrase per line (predicates, "none", class names). Output: JSON lines {"text", "embedding"} with the
paper's settings: task "text-matching", vectors truncated to 512 dimensions. Use it with
`splatrel supervise DATA --text-encoder table:table.jsonl`.
"""
import argparse
import json
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("phrases", help="text file, one phrase per line")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--model", default="jinaai/jina-embeddings-v3")
    ap.add_argument("--dim", type=int, default=512)
    a = ap.parse_args()
    with open(a.phrases, encoding="utf-8") as f:
        phrases = sorted({line.strip() for line in f if line.strip()} | {"none"})
    try:
        from sentence_transformers import SentenceTransformer
    except ImportError:
        sys.exit("needs sentence-transformers (pip install sentence-transformers)")
    model = SentenceTransformer(a.model, trust_remote_code=True)
    vecs = model.encode(phrases, task="text-matching", prompt_name="text-matching", truncate_dim=a.dim)
    tmp = a.output + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        for p, v in zip(phrases, vecs):
            f.write(json.dumps({"text": p, "embedding": [float(x) for x in v]}) + "\n")
    import os
    os.replace(tmp, a.output)
    print(f"wrote {len(phrases)} embeddings of {a.dim} dimensions to {a.output}")


if __name__ == "__main__":
    main()
