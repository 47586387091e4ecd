/* QEMU's mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7) both map 4 MiB of code memory at
   0x00000000 and 4 MiB of data RAM at 0x20000000. cortex-m-rt's link.x includes this file. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
