#include <cstdio>
int main() { std::puts("splatrel"); return 0; }
