/* Prints the layout of the comedilib structs maglevd builds or reads, and checks the
 * prototypes it calls: built with -DREAL against <comedilib.h>, or against the fake's
 * own definitions (fake_comedi.c).  tests/test_comedi_card.py compares the output with
 * hal/comedi_lib.py's layouts. */
#include <stddef.h>
#include <stdio.h>
#ifdef REAL
#include <comedilib.h>
typedef comedi_polynomial_t polynomial_t;
/* each prototype hal/comedi_lib.py and the fake declare, assigned to a pointer of that
 * type: a mismatch with the real header is a compile error (-Werror) */
comedi_t *(*p_open)(const char *) = comedi_open;
int (*p_close)(comedi_t *) = comedi_close;
int (*p_errno)(void) = comedi_errno;
const char *(*p_strerror)(int) = comedi_strerror;
int (*p_n_subd)(comedi_t *) = comedi_get_n_subdevices;
const char *(*p_driver)(comedi_t *) = comedi_get_driver_name;
const char *(*p_board)(comedi_t *) = comedi_get_board_name;
int (*p_type)(comedi_t *, unsigned int) = comedi_get_subdevice_type;
int (*p_find)(comedi_t *, int, unsigned int) = comedi_find_subdevice_by_type;
int (*p_flags)(comedi_t *, unsigned int) = comedi_get_subdevice_flags;
int (*p_n_chan)(comedi_t *, unsigned int) = comedi_get_n_channels;
lsampl_t (*p_maxdata)(comedi_t *, unsigned int, unsigned int) = comedi_get_maxdata;
int (*p_n_ranges)(comedi_t *, unsigned int, unsigned int) = comedi_get_n_ranges;
comedi_range *(*p_range)(comedi_t *, unsigned int, unsigned int, unsigned int) = comedi_get_range;
int (*p_insnlist)(comedi_t *, comedi_insnlist *) = comedi_do_insnlist;
int (*p_generic)(comedi_t *, unsigned int, comedi_cmd *, unsigned int, unsigned int) = comedi_get_cmd_generic_timed;
char *(*p_calpath)(comedi_t *) = comedi_get_default_calibration_path;
comedi_calibration_t *(*p_parse)(const char *) = comedi_parse_calibration_file;
void (*p_cleanup)(comedi_calibration_t *) = comedi_cleanup_calibration;
int (*p_softcal)(unsigned, unsigned, unsigned, enum comedi_conversion_direction, const comedi_calibration_t *,
		 comedi_polynomial_t *) = comedi_get_softcal_converter;
#define INSN_READ_VALUE INSN_READ
#define INSN_WRITE_VALUE INSN_WRITE
#define CR(c, r, a) CR_PACK(c, r, a)
#else
#include "fake_comedi.c"
typedef comedi_polynomial_t polynomial_t;
#define INSN_READ_VALUE INSN_READ
#define INSN_WRITE_VALUE INSN_WRITE
#define CR(c, r, a) ((((a) & 0x3) << 24) | (((r) & 0xff) << 16) | (c))
#endif

#define F(type, field) printf(#type "." #field " %zu %zu\n", offsetof(type, field), sizeof(((type *)0)->field))
int main(void)
{
	printf("comedi_insn %zu\n", sizeof(comedi_insn));
	F(comedi_insn, insn); F(comedi_insn, n); F(comedi_insn, data); F(comedi_insn, subdev);
	F(comedi_insn, chanspec); F(comedi_insn, unused);
	printf("comedi_insnlist %zu\n", sizeof(comedi_insnlist));
	F(comedi_insnlist, n_insns); F(comedi_insnlist, insns);
	printf("comedi_range %zu\n", sizeof(comedi_range));
	F(comedi_range, min); F(comedi_range, max); F(comedi_range, unit);
	printf("comedi_polynomial_t %zu\n", sizeof(polynomial_t));
	F(polynomial_t, coefficients); F(polynomial_t, expansion_origin); F(polynomial_t, order);
	printf("comedi_cmd %zu\n", sizeof(comedi_cmd));
	F(comedi_cmd, convert_arg); F(comedi_cmd, chanlist); F(comedi_cmd, chanlist_len); F(comedi_cmd, data);
	F(comedi_cmd, data_len);
	printf("INSN_READ %u\nINSN_WRITE %u\nCR_PACK(3,2,1) %u\n", (unsigned)INSN_READ_VALUE, (unsigned)INSN_WRITE_VALUE,
	       (unsigned)CR(3, 2, 1));
	return 0;
}
